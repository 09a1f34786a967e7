"""The standard baud rates of each protocol and a model's baud-rate register, both ways.

Protocol 1.0 servos (AX-12A, AX-18A, MX-28) run their catalogue ``baud_clock_bps / (n + 1)``
(2 Mbps / (n + 1)) for register value ``n`` (heard within 3 %); X-series servos (Protocol 2.0),
which have no baud clock, take one value per rate from a table (:data:`~.emulator2.X_BAUD_BPS`).
The rates listed are those ``hexcpg scan`` tries (issue 25).
"""

from __future__ import annotations

from ..errors import ParameterError
from ..servo_units import BAUD_TOLERANCE, baud_rate_bps
from ..servos import ServoModel
from .emulator2 import X_BAUD_BPS

# issue 25, from the e-manuals' baud tables: Protocol 1.0 fastest first, then Protocol 2.0
P1_BAUDS_BPS = (1_000_000, 500_000, 400_000, 250_000, 200_000, 115_200, 57_600, 9_600)
P2_BAUDS_BPS = (4_500_000, 4_000_000, 3_000_000, 2_000_000, 1_000_000, 115_200, 57_600, 9_600)


def protocol_bauds(protocol: float) -> tuple[int, ...]:
    """The standard rates of ``protocol`` (1.0 or 2.0), fastest first."""
    if protocol not in (1.0, 2.0):
        raise ParameterError("protocol", protocol, "1.0 or 2.0")
    return P1_BAUDS_BPS if protocol == 1.0 else P2_BAUDS_BPS


def baud_register(model: ServoModel, bps: float) -> int | None:
    """The value of ``model``'s baud-rate register that runs ``bps`` (within 3 %), or None."""
    if model.baud_clock_bps is None:
        return next((v for v, rate in X_BAUD_BPS.items() if abs(rate - bps) <= BAUD_TOLERANCE * bps), None)
    n = max(round(model.baud_clock_bps / bps - 1), 0)
    reg = model.register("baud_rate")
    if not reg.accepts(n) or abs(baud_rate_bps(model, n) - bps) > BAUD_TOLERANCE * bps:
        return None
    return n


def register_baud(model: ServoModel, raw: int) -> int:
    """The standard rate (bps) that ``model``'s baud-rate register value ``raw`` runs: one of its
    protocol's list where within 3 %, else the register's own rate rounded to 1 bps."""
    if model.baud_clock_bps is None:
        if raw not in X_BAUD_BPS:
            raise ParameterError("baud_rate", raw, f"one of {sorted(X_BAUD_BPS)} ({model.name})")
        return X_BAUD_BPS[raw]
    rate = baud_rate_bps(model, raw)
    near = [b for b in P1_BAUDS_BPS if abs(rate - b) <= BAUD_TOLERANCE * b]
    return near[0] if near else round(rate)


__all__ = ["P1_BAUDS_BPS", "P2_BAUDS_BPS", "baud_register", "protocol_bauds", "register_baud"]
