"""How closely a walk keeps to its design: legs in the air, and the static margin its geometry allows.

:func:`gait_fidelity` walks a gait kinematically and compares it with the ideal schedule
of the same robot: every leg swings for exactly ``(1 - duty) T`` from its designed
phase, its stance foot moves at constant speed from the front to the back of the stroke,
and no swings overlap. The ideal margin is the static stability margin of that schedule
(the best this foot layout and stroke allow for the gait); the measured one is the walk's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..cpg.gaits import gait_spec
from ..legs import N_LEGS
from ..locomotion.mapping import designed_lifted
from ..stability import stability_trace
from .kinematic_walk import WalkResult, kinematic_walk

# Samples per cycle of the ideal schedule.
IDEAL_SAMPLES = 2000


@dataclass(frozen=True)
class GaitFidelity:
    """A gait's walk against its design.

    Attributes
    ----------
    gait, preset : what walked.
    designed_lifted : legs the design lifts at once (wave 1, quadruped 2, tripod 3).
    max_lifted : the most legs in the air on any tick of the walk, the start included.
    ticks_over : ticks with more legs in the air than ``designed_lifted``.
    margin_m : the walk's static stability margin (after its first cycle).
    ideal_margin_m : the ideal schedule's margin on the same feet and stroke.
    ticks : the ticks of the walk, the start included (``ticks_over`` counts among them).
    """

    gait: str
    preset: str
    designed_lifted: int
    max_lifted: int
    ticks_over: int
    margin_m: float
    ideal_margin_m: float
    ticks: int

    @property
    def margin_ratio(self) -> float:
        """The walk's margin over the ideal one (1 = as good as the geometry allows)."""
        return self.margin_m / self.ideal_margin_m

    def to_dict(self) -> dict[str, object]:
        return {**asdict(self), "margin_ratio": self.margin_ratio}


def ideal_margin_m(res: WalkResult, samples: int = IDEAL_SAMPLES) -> float:
    """The static margin of ``res``'s gait on the ideal schedule, with the walk's own feet and stroke.

    The stance feet are taken from the walk: P_0 is the mean of each foot over the measured
    cycles and the stroke its fore-aft travel in stance, so the two margins compare the
    schedules only.
    """
    spec = gait_spec(res.gait, res.preset)
    phase0 = spec.target_phase()
    duty = res.designed_duty_factor
    log = res.log
    start = int(round(res.period_s / (log.t[1] - log.t[0])))
    feet = log.foot[start:, :, :2]
    stance = ~log.swing[start:]
    p0 = np.array([feet[stance[:, i], i].mean(axis=0) for i in range(N_LEGS)])
    travel = np.array([np.ptp(feet[stance[:, i], i, 0]) for i in range(N_LEGS)])
    phi = np.arange(samples) / samples
    # leg i swings on [phase_i, phase_i + 1 - duty), then stands for duty of the cycle
    since = (phi[:, None] - phase0[None, :]) % 1.0
    down = since >= 1.0 - duty
    s = np.clip((since - (1.0 - duty)) / duty, 0.0, 1.0)  # stance progress, 0 at touchdown
    xy = np.repeat(p0[None], samples, axis=0)
    xy[..., 0] += travel[None, :] * (0.5 - s)  # front of the stroke at touchdown, back at lift-off
    return stability_trace(xy, down, (0.0, 0.0), 0.0).margin_min_m


def gait_fidelity(gait: str, preset: str = "default", cycles: int = 6) -> GaitFidelity:
    """Walk ``gait`` for ``cycles`` cycles and compare it with its design (see the module)."""
    return fidelity_of(kinematic_walk(gait, preset, cycles=cycles))


def fidelity_of(res: WalkResult) -> GaitFidelity:
    """How the walk ``res`` (of one gait) keeps to its design (see the module); ``hexcpg walk`` prints it."""
    lifted = res.log.swing.sum(axis=1)
    n = designed_lifted(res.designed_duty_factor)
    return GaitFidelity(
        gait=res.gait,
        preset=res.preset,
        designed_lifted=n,
        max_lifted=int(lifted.max()),
        ticks_over=int(np.sum(lifted > n)),
        margin_m=res.stability.margin_min_m,
        ideal_margin_m=ideal_margin_m(res),
        ticks=len(lifted),
    )


def walk_report(res: WalkResult, run: dict[str, object], with_fidelity: bool = True) -> tuple[dict[str, object], str]:
    """What ``hexcpg walk`` prints of a walk: its metrics and ``run`` (the loop's result) as JSON,
    and their summary; with ``with_fidelity`` (a walk of one gait) how it keeps to its design
    (docs/thesis-notes.md S4)."""
    d: dict[str, object] = {**res.to_dict(), "run": run}
    fidelity = ""
    if with_fidelity:
        f = fidelity_of(res)
        d["fidelity"] = f.to_dict()
        fidelity = (
            f"  legs in the air at most {f.max_lifted} (designed {f.designed_lifted}; {f.ticks_over} of "
            f"{f.ticks} ticks over); ideal schedule's margin {1e3 * f.ideal_margin_m:.1f} mm "
            f"(walk / ideal {f.margin_ratio:.3f})\n"
        )
    duty = ", ".join(f"{k} {v:.3f}" for k, v in res.duty_factor.items())
    stable = "statically stable" if res.stability.statically_stable else "NOT statically stable"
    summary = (
        f"{res.gait} gait, {res.preset} preset, {res.law} law, {res.cycles} cycles measured\n"
        f"  duty factor (designed {res.designed_duty_factor:.3f}): {duty}\n"
        f"  stability margin min {1e3 * res.stability.margin_min_m:.1f} mm -> {stable}\n"
        f"{fidelity}"
        f"  tracking error max {1e3 * res.tracking_error_max_m:.3f} mm; "
        f"{res.saturated_ticks} saturated leg-ticks, {res.unreachable_ticks} unreachable\n"
        f"  body speed {res.body_speed_mps:.4f} m/s, yaw rate {res.yaw_rate_rad_s:.4f} rad/s"
    )
    return d, summary
