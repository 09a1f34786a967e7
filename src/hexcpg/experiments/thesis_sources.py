"""Where in the thesis each claim of ``hexcpg reproduce`` stands: its section, figure, table or
equation, and the sentence it tests, quoted as printed (the thesis's own LaTeX left in).

A check with no such sentence (a figure the sentence is not about, a definition, a
specification line, future work) is not a claim of the thesis: the report lists it in its
"beyond the thesis" table, with no verdict, and :data:`BEYOND` says why.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class ThesisSource:
    """Where a claim is printed: ``where`` (e.g. "3.2.1, Fig. 3.2") and ``quote``, the sentence."""

    where: str
    quote: str


_SLOPE = (
    "1.3, Ch. 5",
    "The simulation and experimental results of walking on the slop plane are presented to verify the "
    "effectiveness of the proposed controllers.",
)

SOURCES: dict[str, ThesisSource] = {
    key: ThesisSource(*v)
    for key, v in {
        "u0 period": (
            "3.2.1, Fig. 3.2",
            "From Fig. 3.2, the value of $u_0$ has no relation with the oscillation period.",
        ),
        "u0 amplitude": (
            "3.2.1, Fig. 3.2",
            "Also, $u_0$ is a relatively independent parameter and mainly determines the output amplitude.",
        ),
        "u0 dead": ("3.2.1, Fig. 3.2", "When $u_0 \\leq 0$ , the outputs go to 0 rapidly."),
        "beta": (
            "3.2.2, Fig. 3.3",
            "From Fig. 3.3, when $\\beta$ becomes larger, the period and the amplitude become smaller rapidly.",
        ),
        "w_fe": (
            "3.2.3, Fig. 3.4",
            "From Fig. 3.4, when $w_{fe}$ becomes larger, the period and the amplitude become larger rapidly.",
        ),
        "tau": ("3.2.4, Fig. 3.5", "When $\\tau$ becomes larger, the period of CPG output becomes larger."),
        "tau_prime": ("3.2.5, Fig. 3.6", "When $\\tau'$ becomes larger, the period of CPG output becomes larger."),
        "wave": (
            "5.1.1, eq. 5.1, Fig. 5.1",
            "The sequence of leg in the swing phase is shown as follows: $L1 \\rightarrow R3 \\rightarrow L2 "
            "\\rightarrow L3 \\rightarrow R2 \\rightarrow R1$ .",
        ),
        "quadruped": (
            "5.1.2, eq. 5.2, Fig. 5.2",
            "In Fig. 5.2, L1 and R2, L2 and R3, L3 and R1 are in same phase each other.",
        ),
        "tripod": (
            "5.1.3, eq. 5.3, Fig. 5.3",
            "In Fig. 5.3, L1, L3 and R2 are in same phase, and L2, R1 and R3 are in same phase.",
        ),
        "wave duty": ("5.1.1", "The duty factor of the proposed wave gait is $5/6$ ."),
        "quadruped duty": ("5.1.2", "The duty factor of the proposed quadruped gait is $2/3$ ."),
        "tripod duty": ("5.1.3", "The duty factor of the proposed tripod gait is 1/2."),
        "cycle 2 s": ("5.2, Fig. 5.4", "From Fig. 5.4, the time of one cycle is 2 seconds."),
        "swing 1 s": (
            "5.2, Fig. 5.4",
            "For tripod gait, the swing phase is 1 second, and the retract phase is 1 second.",
        ),
        "lift": (
            "5.2, Figs. 5.5-5.6",
            "The attitude is increased in swing phase and keeps constant in the retract phase.",
        ),
        "converge": (
            "5.3, Fig. 5.8",
            "After 0.3 second, the errors converge to zero from initial errors since the end effector reaches "
            "$P_{d1}$ with lifting up state of swing phase.",
        ),
        "retract error": (
            "5.3, Fig. 5.8",
            "From 1 second to 2 seconds, the end effector in the retract phase and tracks the trajectory from "
            "$P_{d2}$ to $P_{d0}$ and the errors are bounded within $\\pm 0.5\\text{mm}$ .",
        ),
        "joint 3": (
            "5.3, Fig. 5.10",
            "The angles of the joints are smooth, and the angle of joint 3 is zero since the objective function "
            "$\\omega(\\mathbf{q})$ is applied.",
        ),
        "joint travel": (
            "6.1, Fig. 5.10",
            "Joint 1 has increased 0.25rad, and joint 2 has increased 0.2 rad in negative direction in the 0.5 "
            "seconds then moved back initial position in the last 0.5 seconds, and joint 4 increased 0.4rad in the "
            "0.5 seconds and moved to initial position after 0.4 seconds.",
        ),
        "stand foot": (
            "5.3, Table 5.4, Fig. 5.7",
            "The end effector of the leg stays at $p_{e0} = [x_{e0}, y_{e0}, z_{e0}]^T$ .",
        ),
        "slope": _SLOPE,
        "slope robot": _SLOPE,
        "attitude": (
            "1.3",
            "The locomotion control of 6LR is divided into gait planning and attitude stabilizing control.",
        ),
        "transition": ("1.4", "Gait transition by changing the connecting weight matrix is achieved."),
        "touch": (
            "2.2.2, Fig. 2.8",
            "When the leg doesn't touch the ground, the masses of joints 2 and 3 will make the load on joint 1 "
            "negative. When the leg touch the ground, the reaction force $\\mathbf{F}_r$ exert on end effector and "
            "make the load on joint 1 positive.",
        ),
    }.items()
}

# Checks the report keeps that test no sentence of the thesis: why each is not a claim.
BEYOND = {
    "2 s other gaits": "Fig. 5.4's 2 s cycle is the tripod's alone (5.2: 'one of tripod gait signals'); "
    "the thesis gives no period for the wave or the quadruped",
    "2 s routes": "other ways hexcpg reaches Fig. 5.4's 2 s (the claim is the tripod row): the same sentence, "
    "not another claim",
    "statically stable": "2.3 defines a statically stable gait; it states no gait's margin",
    "stall torque": "Table 2.1 is the AX-12A's specification, not a claim about the walk",
    "imu": "Fig. 2.10 is the mySen-M's specification, not a claim about the walk",
    "rough": "6.2: 'the rough terrain condition is not considered' (future work)",
}


def _normal(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


def unsourced(rows: Iterable[dict], thesis_text: str | None = None) -> list[str]:
    """The claim rows (``Claim.to_dict()``) with no thesis source: no section, figure, table or
    equation in ``source``, no quoted sentence, or (given ``thesis_text``) a quote not in it."""
    bad = []
    text = _normal(thesis_text) if thesis_text is not None else None
    for r in rows:
        where, quote = r.get("source", ""), r.get("quote", "")
        if not re.search(r"(\d\.\d|Fig\.|Table|eq\.|Ch\. \d)", where) or len(quote.split()) < 4:
            bad.append(f"{r.get('claim', '?')}: no thesis source")
        elif text is not None and _normal(quote) not in text:
            bad.append(f"{r.get('claim', '?')}: the quote is not in the thesis")
    return bad
