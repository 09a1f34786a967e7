"""The open pages of the dashboard and their outboxes, fed from any thread (the walk's) through
the event loop. Apart from :mod:`.app` so that :mod:`.session`, which owns them, and the app,
which serves them, import it and not each other."""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from typing import Any

QUEUE_FRAMES = 8  # frames held for a slow browser; older ones are dropped, never the newest (nor a reply)


class Outbox:
    """One page's messages waiting to be sent, fed from any thread through the event loop:
    at most :data:`QUEUE_FRAMES` tick frames (a slow page loses the oldest), and every reply."""

    def __init__(self) -> None:
        self._items: deque[tuple[bool, str]] = deque()
        self._frames = 0
        self.ready = asyncio.Event()

    def put(self, text: str, frame: bool) -> None:
        """On the event loop only: queue ``text`` (``frame``: a tick, which may be dropped)."""
        if frame:
            if self._frames >= QUEUE_FRAMES:
                for i, (is_frame, _) in enumerate(self._items):
                    if is_frame:
                        del self._items[i]
                        self._frames -= 1
                        break
            self._frames += 1
        self._items.append((frame, text))
        self.ready.set()

    async def get(self) -> str:
        while not self._items:
            self.ready.clear()
            await self.ready.wait()
        frame, text = self._items.popleft()
        self._frames -= frame
        return text


class Clients:
    """The open pages (by number) and their outboxes, fed from any thread."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.pages: dict[int, Outbox] = {}  # changed on the event loop only

    def _call(self, fn: Callable[..., None], *args: Any) -> None:
        loop = self.loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the event loop closed meanwhile
            pass

    def publish(self, text: str) -> None:
        """Thread-safe: ``text`` (not a frame: never dropped) to every page."""
        self._call(self._put_all, text, False)

    def publish_frame(self, text: str) -> None:
        """Thread-safe: a tick frame to every page (a slow page's oldest frame is dropped)."""
        self._call(self._put_all, text, True)

    def send(self, page: int, text: str) -> None:
        """Thread-safe: ``text`` to page ``page`` only (nothing if it has gone)."""
        self._call(self._put_one, page, text)

    def _put_all(self, text: str, frame: bool) -> None:
        for box in list(self.pages.values()):
            box.put(text, frame)

    def _put_one(self, page: int, text: str) -> None:
        box = self.pages.get(page)
        if box is not None:
            box.put(text, False)


__all__ = ["QUEUE_FRAMES", "Clients", "Outbox"]
