"""What an emulator (:mod:`.emulator`) injects and counts: :class:`FaultSpec` (and its string
form, :func:`parse_faults`), the bus's statistics (:class:`BusStats`) and the emulator's own
timing (:class:`EmulatorTiming`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import ParameterError

# dynamixel_sdk PortHandler.setPacketTimeout: 2 x 16 ms latency timer + 2 ms + bytes;
# a status sent 50 ms late therefore arrives after the SDK has given up on it.
LATE_DELAY_S = 0.050
TIMING_SAMPLES = 4096  # replies kept for the emulator's own timing figures
FAULT_KEYS = ("corrupt", "drop", "late", "late_s", "missing", "overload", "overheat", "reset_id", "seed")


@dataclass(frozen=True)
class FaultSpec:
    """Faults to inject, all off by default.

    Attributes
    ----------
    corrupt, drop, late : probability, per status packet, of flipping bits in one of
        its bytes, of not sending it, of sending it ``late_s`` late.
    late_s : how late, in wall-clock seconds; the default beats the SDK's default
        34 ms timeout (raise it where the SDK's latency timer is raised).
    missing : original IDs of servos that are not on the bus at all.
    overload, overheat : (original ID, onset in s of bus time) pairs: from the onset
        the servo's status carries that alarm bit and, as its shutdown register asks
        (factory: both), its torque drops.
    reset_id : (original ID, time in s of bus time) pairs: at that time the servo loses
        its settings as in a brown-out: factory control table, ID 1, torque off.
    seed : seed of the generator that draws the random faults.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    late: float = 0.0
    late_s: float = LATE_DELAY_S
    missing: tuple[int, ...] = ()
    overload: tuple[tuple[int, float], ...] = ()
    overheat: tuple[tuple[int, float], ...] = ()
    reset_id: tuple[tuple[int, float], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("corrupt", "drop", "late"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ParameterError(name, v, "a probability in [0, 1]")
        if not (isinstance(self.late_s, (int, float)) and 0.0 < self.late_s < math.inf):
            raise ParameterError("late_s", self.late_s, "a finite time > 0 s")
        for name in ("overload", "overheat", "reset_id"):
            for _servo, t in getattr(self, name):
                if not (math.isfinite(t) and t >= 0.0):
                    raise ParameterError(f"{name} time", t, "a finite time >= 0 s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("faults seed", self.seed, "a whole number >= 0")

    @property
    def servos(self) -> set[int]:
        """Every original ID named by a fault."""
        named = set(self.missing)
        for pairs in (self.overload, self.overheat, self.reset_id):
            named.update(s for s, _ in pairs)
        return named


def parse_faults(spec: str) -> FaultSpec:
    """A :class:`FaultSpec` from ``"key=value,..."``.

    Keys: ``corrupt``, ``drop``, ``late`` (probabilities), ``late_s`` (seconds),
    ``missing`` (IDs joined by
    ``+``), ``overload``, ``overheat``, ``reset_id`` (``ID`` or ``ID@seconds`` joined by
    ``+``) and ``seed`` (an integer). Example:
    ``"corrupt=0.01,drop=0.01,late=0.005,missing=5+7,overload=12,reset_id=1@2.0,seed=0"``.
    """
    allowed = f"comma-separated key=value pairs with keys from {', '.join(FAULT_KEYS)}"
    values: dict[str, Any] = {}  # FaultSpec's keyword arguments, each of its field's type
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        key, sep, value = (x.strip() for x in item.partition("="))
        if not sep or key not in FAULT_KEYS or key in values:
            raise ParameterError("faults", item, allowed + ", each at most once")
        try:
            if key in ("corrupt", "drop", "late", "late_s"):
                values[key] = float(value)
            elif key == "seed":
                values[key] = int(value)
            elif key == "missing":
                values[key] = tuple(int(x) for x in value.split("+"))
            else:
                pairs = []
                for x in value.split("+"):
                    servo, _, at = x.partition("@")
                    pairs.append((int(servo), float(at) if at else 0.0))
                values[key] = tuple(pairs)
        except ValueError:
            raise ParameterError(key, value, "a number, or IDs like 5+7, or ID@seconds like 1@2.0") from None
    return FaultSpec(**values)


# --- statistics --------------------------------------------------------------------------
@dataclass(frozen=True)
class BusStats:
    """What crossed the virtual bus since the last :meth:`~.emulator.Emulator.reset_stats`.

    ``bus_time_s`` is the sum of the byte times of every byte in and out plus the
    return delay of every status sent: the bus's busy time, while
    :attr:`~.emulator.Emulator.time_s` also counts idle time. ``packets_in`` counts well-formed instruction
    packets; frames with a bad checksum are ``checksum_errors``, noise between frames
    ``garbage_bytes``. ``packets_out`` counts statuses written (late ones included,
    dropped ones not); ``error_statuses`` those with a non-zero error byte.
    """

    bus_time_s: float = 0.0
    packets_in: int = 0
    packets_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    checksum_errors: int = 0
    garbage_bytes: int = 0
    error_statuses: int = 0
    dropped: int = 0
    corrupted: int = 0
    late: int = 0
    collisions: int = 0


def zero_counts() -> dict[str, Any]:
    return asdict(BusStats())


@dataclass(frozen=True)
class EmulatorTiming:
    """How fast the emulator itself is, on the wall clock (:meth:`~.emulator.Emulator.timing`).

    ``processing_*_s``: from the instruction's bytes read off the pty to its status
    built (the emulator's own work, all Python); ``lateness_*_s``: how long after its
    due time (instruction + status on the wire + return delay + adapter latency) a status
    was written to the pty (its due time less the pty's hop out). Medians and 90th
    percentiles over the last ``replies`` statuses (at most :data:`TIMING_SAMPLES`).
    ``pty_hop_in_s``, ``pty_hop_out_s``: the pty's one-way hop measured at start
    (realtime mode; see :data:`PTY_HOP_SAMPLES`), credited to the wire.
    """

    replies: int
    processing_median_s: float
    processing_p90_s: float
    lateness_median_s: float
    lateness_p90_s: float
    latency_s: float
    pty_hop_in_s: float = 0.0
    pty_hop_out_s: float = 0.0


__all__ = [
    "FAULT_KEYS",
    "LATE_DELAY_S",
    "TIMING_SAMPLES",
    "BusStats",
    "EmulatorTiming",
    "FaultSpec",
    "parse_faults",
    "zero_counts",
]
