"""A page's burst of live changes, from its own process (as a browser is): ``python
ws_burst_client.py URL MESSAGES_JSON`` connects to ``hexcpg serve``'s WebSocket, starts the walk,
sends each message 2 ms after the last (as fast as a slider drags) with the page's heartbeat every
0.1 s beside them, collects one answer (``ack`` or ``error``) per message, stops the walk and prints
the answers as one JSON list. A client in the server's process (tests/test_serve.py's other
tests) competes with the walk's thread for the interpreter: timed there, a tick measures the test."""

from __future__ import annotations

import asyncio
import json
import sys

import websockets

BEAT_S = 0.1
GAP_S = 0.002


async def _until(ws, kinds: tuple[str, ...]) -> dict:
    while True:
        m = json.loads(await asyncio.wait_for(ws.recv(), timeout=5))
        if m["type"] in kinds:
            return m


async def main(url: str, messages: list[dict]) -> list[dict]:
    async with websockets.connect(url, max_size=None) as ws:
        await _until(ws, ("hello",))

        async def beat() -> None:
            while True:
                await ws.send(json.dumps({"beat": True}))
                await asyncio.sleep(BEAT_S)

        beats = asyncio.create_task(beat())
        await ws.send(json.dumps({"walk": True}))
        await _until(ws, ("status",))
        for m in messages:
            await ws.send(json.dumps(m))
            await asyncio.sleep(GAP_S)
        answers = [await _until(ws, ("ack", "error")) for _ in messages]
        await ws.send(json.dumps({"stop": True}))
        beats.cancel()
        return answers


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main(sys.argv[1], json.loads(sys.argv[2])))))
