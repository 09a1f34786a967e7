"""The one-leg tracking experiment of thesis Section 5.3 (Tables 5.2-5.4, Figs. 5.8-5.11).

One leg (L1) starts at Table 5.4's stand pose and follows one 2 s tripod cycle of
eqs. 4.2-4.3 (swing 1 s, retract 1 s, r = 70 mm, k_z = 0.05, beta = 0). What the thesis
specifies, and what it leaves open, is resolved as follows (docs/thesis-notes.md, T1-T5):

* pose: theta = [0, +pi/2, 0, 0] (Table 5.4 prints -pi/2, which puts the foot above
  the hip); P_0 is Table 5.4's printed [0.129, 0, -0.188] m, 7.7 mm above where the
  pose puts the foot, which is the "initial error" of Fig. 5.8;
* signal: Table 5.1's oscillator slowed to the 2 s cycle of Fig. 5.4 (the printed
  tripod matrix runs away, so no thesis network makes that cycle);
* sample time and gains: the thesis gives none; :data:`SCENARIO_DT_S` and the laws'
  defaults are the measured choices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cpg.network import CPGNetwork
from ..cpg.oscillator import KimuraParams
from ..kinematics.body import leg_to_body
from ..legs import N_LEGS
from ..locomotion.mapping import mapping_preset
from ..locomotion.tracking import TrackingParams
from ..locomotion.walker import Walker, WalkLog, run_ticks
from ..robot import Robot, load_robot

# Table 5.4 (printed in "mm"; the values are metres) and its pose, theta2's sign corrected.
TABLE_5_4_FOOT_M = (0.129, 0.0, -0.188)
TABLE_5_4_Q_RAD = (0.0, np.pi / 2, 0.0, 0.0)
# Table 5.1's oscillator has a 0.6273 s period (Euler, 1 ms); this scale makes it 2 s.
SCENARIO_TIME_SCALE = 2.0 / 0.6273
SCENARIO_DT_S = 1e-4  # 10 kHz: the thesis law needs it (thesis-notes T3)
SCENARIO_LEG = 0  # L1
# Section 5.3: "after 0.3 s the errors converge"; "within +-0.5 mm" in retract.
THESIS_CONVERGE_S = 0.3
THESIS_RETRACT_BOUND_M = 5e-4


@dataclass(frozen=True)
class TrackResult:
    """The Section 5.3 measurements of one law.

    Attributes
    ----------
    law : the tracking law.  dt_s : sample time.
    converge_time_s : first time the error is within ``THESIS_RETRACT_BOUND_M``.
    retract_error_max_m : max |e| over the retract phase.
    swing_error_max_m : max |e| over the swing, after ``converge_time_s``.
    joint3_max_abs_rad : max |theta3| over the cycle.
    saturated_ticks : ticks in which a velocity or position limit acted.
    unreachable_ticks : ticks with a target outside the leg's reach.
    log : the recorded cycle (all six legs; the experiment's leg is ``leg``).
    """

    law: str
    dt_s: float
    converge_time_s: float
    retract_error_max_m: float
    swing_error_max_m: float
    joint3_max_abs_rad: float
    saturated_ticks: int
    unreachable_ticks: int
    period_s: float
    leg: int
    log: WalkLog

    @property
    def meets_thesis(self) -> bool:
        """Converged within 0.3 s and within +-0.5 mm all through retract."""
        return self.converge_time_s <= THESIS_CONVERGE_S and self.retract_error_max_m <= THESIS_RETRACT_BOUND_M

    def to_dict(self) -> dict[str, object]:
        return {
            "law": self.law,
            "dt_s": self.dt_s,
            "converge_time_s": self.converge_time_s,
            "retract_error_max_m": self.retract_error_max_m,
            "swing_error_max_m": self.swing_error_max_m,
            "joint3_max_abs_rad": self.joint3_max_abs_rad,
            "saturated_ticks": self.saturated_ticks,
            "unreachable_ticks": self.unreachable_ticks,
            "period_s": self.period_s,
            "meets_thesis": self.meets_thesis,
        }

    def summary(self) -> str:
        """What ``hexcpg track`` prints: the figures beside the thesis's."""
        return (
            f"Section 5.3 with the {self.law} law (dt {self.dt_s:g} s): converges in "
            f"{self.converge_time_s:.3f} s (thesis 0.3 s); retract |e| <= "
            f"{1e3 * self.retract_error_max_m:.4f} mm (thesis 0.5 mm); |theta3| <= "
            f"{self.joint3_max_abs_rad:.2e} rad; {self.saturated_ticks} saturated ticks"
            + ("" if self.meets_thesis else "; does NOT meet the thesis's figures")
        )


def scenario_network() -> CPGNetwork:
    """Six uncoupled Table 5.1 oscillators with a 2 s cycle (only L1's is tracked)."""
    return CPGNetwork(np.zeros((N_LEGS, N_LEGS)), KimuraParams(time_scale=SCENARIO_TIME_SCALE))


def track_section_5_3(
    law: str = "thesis", tracking: TrackingParams | None = None, robot: Robot | None = None
) -> TrackResult:
    """Run the Section 5.3 cycle with ``law`` (or fully given ``tracking`` parameters)."""
    robot = robot or load_robot()
    tracking = tracking or TrackingParams(law=law, dt=SCENARIO_DT_S)
    q0 = np.tile(np.array(TABLE_5_4_Q_RAD), (N_LEGS, 1))
    feet0 = leg_to_body(robot, np.array(TABLE_5_4_FOOT_M))
    walker, state = Walker.create(
        robot,
        scenario_network(),
        duty_factor=0.5,
        mapping=mapping_preset("thesis"),
        tracking=tracking,
        feet0=feet0,
        q0=q0,
        align_leg=SCENARIO_LEG,
    )
    n = int(round(walker.calibration.period_s / tracking.dt))
    _, log = run_ticks(walker, state, n)
    return summarise(log, tracking, walker.calibration.period_s, SCENARIO_LEG)


def summarise(log: WalkLog, tracking: TrackingParams, period_s: float, leg: int) -> TrackResult:
    """The Section 5.3 measurements of leg ``leg`` from a recorded cycle."""
    e = np.linalg.norm(log.error[:, leg], axis=1)
    within = np.flatnonzero(e <= THESIS_RETRACT_BOUND_M)
    converge = float(log.t[within[0]]) if within.size else float("inf")
    retract, swing = ~log.swing[:, leg], log.swing[:, leg] & (log.t >= converge)
    return TrackResult(
        law=tracking.law,
        dt_s=tracking.dt,
        converge_time_s=converge,
        retract_error_max_m=float(e[retract].max()) if retract.any() else 0.0,
        swing_error_max_m=float(e[swing].max()) if swing.any() else 0.0,
        joint3_max_abs_rad=float(np.abs(log.q[:, leg, 2]).max()),
        saturated_ticks=int(log.saturated[:, leg].sum()),
        unreachable_ticks=int(log.unreachable[:, leg].sum()),
        period_s=float(period_s),
        leg=leg,
        log=log,
    )
