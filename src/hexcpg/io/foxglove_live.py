"""The run live in Foxglove (``--foxglove [HOST:]PORT``): a Foxglove WebSocket server
(``foxglove-sdk``, subprotocol ``foxglove.websocket.v1``) publishing the topics of the ROS 2
bag (:mod:`hexcpg.io.ros2_topics`), the same CDR messages with the same ``ros2msg`` schemas.

The server binds loopback unless told otherwise: the Foxglove protocol has no
authentication, so any other address needs ``--foxglove-public`` (:func:`parse_address`), and
the command says, on stderr, that the stream is open to the network. ``/robot_description``
is latched: sent again to each client that subscribes to it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import HexcpgError, ParameterError
from ..locomotion.controller import Action, Observation
from ..robot import Robot
from .bag_recorder import log_observer
from .ros2_bag import EventTracker, end_events, urdf_text
from .ros2_msgs import TOPICS, schema_name, schema_text
from .ros2_topics import BasePose, TickEncoder, encode_event, encode_string, stamp_ns
from .telemetry import TickMargins, tick_margin

LOOPBACK_HOSTS = ("127.0.0.1", "::1", "localhost")
DEFAULT_FOXGLOVE_PORT = 8766  # Foxglove's own default is 8765, hexcpg serve's HTTP port


@dataclass(frozen=True)
class Address:
    host: str
    port: int

    @property
    def public(self) -> bool:
        return self.host not in LOOPBACK_HOSTS


def parse_address(text: str, public_ok: bool, option: str = "--foxglove") -> Address:
    """``[HOST:]PORT`` (``[::1]:PORT`` for IPv6; PORT 0 = any free one) -> :class:`Address`;
    a host off loopback only with ``public_ok`` (``--foxglove-public``)."""
    host, sep, port_text = text.rpartition(":")
    host = host.strip("[]") if sep else "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or not host:
        raise ParameterError(option, text, "[HOST:]PORT with PORT in 0..65535 (0: any free port), e.g. 8766")
    addr = Address(host, port)
    if addr.public and not public_ok:
        raise ParameterError(
            option,
            text,
            f"on loopback ({', '.join(LOOPBACK_HOSTS)}) unless --foxglove-public is given: the Foxglove "
            "protocol has no authentication, so anyone who reaches the port sees the robot's data",
        )
    return addr


def _latch(server: FoxgloveServer) -> Any:
    """The server's listener (foxglove.ServerListener): each subscription to it told."""
    from foxglove import ServerListener

    class Latch(ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            server.subscribed(channel.topic)

    return Latch()


class FoxgloveServer:
    """A started Foxglove WebSocket server with a channel for every topic; :meth:`publish`
    sends a message, :meth:`stop` closes it."""

    def __init__(self, addr: Address, robot: Robot):
        try:
            import foxglove
        except ImportError:  # pragma: no cover - a dependency
            raise HexcpgError("--foxglove needs foxglove-sdk: pip install foxglove-sdk") from None
        self._context = foxglove.Context()
        self._robot_description = encode_string(urdf_text(robot))
        schemas = {
            typ: foxglove.Schema(name=schema_name(typ), encoding="ros2msg", data=schema_text(typ).encode())
            for typ in set(TOPICS.values())
        }
        self._channels = {
            topic: foxglove.Channel(topic, schema=schemas[typ], message_encoding="cdr", context=self._context)
            for topic, typ in TOPICS.items()
        }
        try:
            self._server = foxglove.start_server(
                name="hexcpg", host=addr.host, port=addr.port, context=self._context, server_listener=_latch(self)
            )
        except Exception as e:  # the SDK's bind error (a port in use, an address not here)
            raise ParameterError("--foxglove", f"{addr.host}:{addr.port}", f"a free port on this host ({e})") from None
        self.host, self.port = addr.host, int(self._server.port)
        self.published = 0

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def subscribed(self, topic: str) -> None:
        """A client subscribed to ``topic``: ``/robot_description`` is latched, sent again."""
        if topic == "/robot_description":
            self._channels[topic].log(self._robot_description, log_time=time.time_ns())

    def publish(self, topic: str, data: bytes, t_ns: int) -> None:
        self._channels[topic].log(data, log_time=t_ns)
        self.published += 1

    def stop(self) -> None:
        self._server.stop()


class FoxgloveLive:
    """Observer: each tick's messages to a :class:`FoxgloveServer`. ``paced``: wait for the
    wall clock to reach each tick (a simulation that would outrun the viewer runs at the
    control rate)."""

    def __init__(
        self,
        server: FoxgloveServer,
        robot: Robot,
        base_pose: BasePose | None = None,
        paced: bool = False,
        margin: Callable[[Action], float] = tick_margin,
    ):
        self.server, self.base_pose, self.paced, self.margin = server, base_pose, paced, margin
        self.encoder = TickEncoder(robot)
        self.events = EventTracker()
        self._wall0: float | None = None
        self._t0 = self._t = 0.0

    def on_tick(self, k: int, obs: Observation, action: Action) -> None:
        t = self._t = action.t_s
        if self._wall0 is None:
            self._wall0, self._t0 = time.monotonic(), t
        elif self.paced:
            wait = self._wall0 + (t - self._t0) - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        ns = stamp_ns(t)
        for kind, detail in self.events.changes(action.gait, action.heading_rad, action.yaw_rate_rad_s):
            self.server.publish("/hexcpg/events", encode_event(t, kind, detail), ns)
        tk = action.tick
        for topic, data in self.encoder.encode(
            t,
            action.gait,
            tk.y,
            tk.swing,
            action.touch,
            action.q,
            obs.q,
            obs.load,
            obs.rpy,
            self.margin(action),
            action.heading_rad,
            action.yaw_rate_rad_s,
            tk.foot,
            self.base_pose() if self.base_pose is not None else None,
        ):
            self.server.publish(topic, data, ns)

    def ended(self, reason: str, ending: str, failed: str | None) -> None:
        ns = stamp_ns(self._t)
        for kind, detail in end_events(reason, ending, failed):
            self.server.publish("/hexcpg/events", encode_event(self._t, kind, detail), ns)

    def close(self) -> None:
        """The server outlives the walk (its owner stops it)."""


def walk_streams(
    logs: Iterable[str | Path],
    robot: Robot,
    base_pose: BasePose | None = None,
    foxglove: FoxgloveServer | None = None,
    paced: bool = False,
    unpaced: bool = False,
    wait: bool = True,
) -> list[Any]:
    """The observers of a walk's ``--log`` files (a CSV or a ROS 2 bag each, by the suffix) and of
    its ``--foxglove`` stream (``base_pose``: the simulation's ground truth of the body, for
    ``odom -> base_link``; ``paced``: :class:`FoxgloveLive`'s; ``unpaced``: the walk runs as fast as
    it can, so a bag's recorder waits for its end to encode it; ``wait``: False starts a bag's recorder
    without waiting for it), sharing each tick's stability margin."""
    margin = TickMargins()  # each tick's stability margin computed once for the logs and the stream
    out: list[Any] = [log_observer(p, robot, base_pose, margin, unpaced, wait) for p in logs]
    if foxglove is not None:
        out.append(FoxgloveLive(foxglove, robot, base_pose, paced, margin))
    return out


def foxglove_server(address: str | None, public_ok: bool, robot: Robot) -> FoxgloveServer | None:
    """The server of ``--foxglove address`` (``public_ok``: ``--foxglove-public``), started and
    announced on stderr, or None without one."""
    if not address:
        return None
    addr = parse_address(address, public_ok)
    server = FoxgloveServer(addr, robot)
    sys.stderr.write(f"hexcpg: Foxglove WebSocket at {server.url} (open it in Foxglove: Open connection)\n")
    if addr.public:
        sys.stderr.write(
            f"hexcpg: warning: the Foxglove stream on {addr.host} is open to the network, without "
            "authentication (--foxglove-public)\n"
        )
    sys.stderr.flush()
    return server
