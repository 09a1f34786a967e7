"""The robot the dashboard's 3D view draws: the URDF that ``hexcpg export --urdf`` writes.

``GET /robot.urdf`` answers it (behind the app's ``Host``/``Origin``/token checks, as every
request is); the page (``static/view3d.js``) parses its links, joints, origins and box,
cylinder and sphere visuals, and turns the joints ``{leg}_j{k}`` by each frame's ``q``.
The XML is built once a server: ``hexcpg serve`` builds it before its address is out
(:meth:`RobotUrdf.prepare`), because built at the first request, during a walk, yourdfpy's first
import (1.4 s here) held the interpreter from the walk's thread: the walk ran at 42 Hz of 100 and
a dead-man stop reached the stand 195 ms after its release. A server in a test builds it at the
first request.
"""

from __future__ import annotations

import threading

from starlette.requests import Request
from starlette.responses import Response

from ..errors import HexcpgError
from ..robot import Robot

URDF_MEDIA_TYPE = "application/xml"


class RobotUrdf:
    """The URDF of ``robot``, built on first use and kept; :meth:`response` is the route."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._xml: bytes | None = None
        self._lock = threading.Lock()

    def xml(self) -> bytes:
        """The export's URDF as bytes (a HexcpgError without yourdfpy, the ``export`` extra)."""
        with self._lock:
            if self._xml is None:
                from ..export.urdf import urdf_xml

                self._xml = urdf_xml(self.robot).encode()  # what export_urdf writes, ros2_control and all
            return self._xml

    def prepare(self) -> None:
        """Build the XML now (where yourdfpy is missing, the route answers why, as before)."""
        try:
            self.xml()
        except HexcpgError:
            pass

    def response(self, request: Request) -> Response:
        """The route (sync: Starlette runs it in its thread pool, off the event loop)."""
        try:
            body = self.xml()
        except HexcpgError as e:  # no yourdfpy: the page says why and draws no robot
            return Response(f"{e}\n", 503, media_type="text/plain")
        return Response(body, media_type=URDF_MEDIA_TYPE, headers={"Cache-Control": "no-store"})
