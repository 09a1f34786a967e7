"""The standard baud rates of each protocol and a model's baud-rate register, both ways.

Protocol 1.0 servos (AX-12A, AX-18A, MX-28) run their catalogue ``baud_clock_bps / (n + 1)``
(2 Mbps / (n + 1)) for register value ``n`` in the register's range (heard within 3 %), but for
the values of their ``baud_table_bps`` (the MX-28's 250-252: 2.25, 2.5, 3 Mbps); X-series servos (Protocol 2.0),
which have no baud clock, take one value per rate from a table (:data:`X_BAUD_BPS`).
The rates listed are those ``hexcpg scan`` tries (issue 25).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ..errors import ParameterError
from ..servo_units import BAUD_TOLERANCE, baud_rate_bps
from ..servos import ServoModel

# e-manual, X-series "Baud Rate (8)": register value -> bps.
X_BAUD_BPS: Mapping[int, int] = MappingProxyType(
    {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000}
)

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
    own = next((v for v, rate in model.baud_table_bps if abs(rate - bps) <= BAUD_TOLERANCE * bps), None)
    if own is not None:
        return own
    n = max(round(model.baud_clock_bps / bps - 1), 0)
    reg = model.register("baud_rate")
    if not reg.accepts(n) or abs(baud_rate_bps(model, n) - bps) > BAUD_TOLERANCE * bps:
        return None
    return n


def register_rate_bps(model: ServoModel, raw: int) -> float | None:
    """bps, the bit rate ``model``'s baud-rate register value ``raw`` runs (None: a value of no rate)."""
    if model.baud_clock_bps is None:
        rate = X_BAUD_BPS.get(raw)
        return None if rate is None else float(rate)
    return baud_rate_bps(model, raw) if model.register("baud_rate").accepts(raw) else None


def model_rates(model: ServoModel) -> str:
    """The bit rates ``model`` runs, in words (for a refusal)."""
    if model.baud_clock_bps is None:
        return f"an X-series bit rate: {', '.join(map(str, X_BAUD_BPS.values()))} bps"
    reg = model.register("baud_rate")
    own = ", ".join(f"{v}: {round(rate)} bps" for v, rate in model.baud_table_bps)
    clock = round(model.baud_clock_bps)
    but = f", but n = {own}" if own else ""
    return f"{clock} bps / (n + 1) within 3 %, n its baud-rate register in {reg.lo}..{reg.hi}{but} (the {model.name})"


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


__all__ = [
    "P1_BAUDS_BPS",
    "P2_BAUDS_BPS",
    "X_BAUD_BPS",
    "baud_register",
    "model_rates",
    "protocol_bauds",
    "register_baud",
    "register_rate_bps",
]
