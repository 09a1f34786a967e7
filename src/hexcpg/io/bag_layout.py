"""One tick of the bag recorder's pipe: its values as one row of float64, column by column
(:mod:`hexcpg.io.bag_recorder`; numpy only, so the recorder process imports little)."""

from __future__ import annotations

import numpy as np

from ..legs import N_LEGS

OPTIONAL = ("q_meas", "load", "rpy", "base")  # what a tick may lack: a flag each in its head
HEAD_WIDTH = 4 + len(OPTIONAL)

Layout = dict[str, tuple[slice, tuple[int, ...]]]


def tick_layout(n_joints: int) -> Layout:
    """One tick's values as one row of float64 (its columns: a slice and a shape each); the pipe
    carries a batch of rows as raw bytes (no pickle). ``head`` is t, heading, yaw rate, the
    gait's index in GAIT_NAMES and one flag for each of :data:`OPTIONAL` (1: the tick has it)."""
    shapes = {
        "head": (HEAD_WIDTH,),
        "y": (N_LEGS,),
        "swing": (N_LEGS,),
        "touch": (N_LEGS,),
        "q_cmd": (N_LEGS, n_joints),
        "q_meas": (N_LEGS, n_joints),
        "load": (N_LEGS, n_joints),
        "rpy": (3,),
        "foot": (N_LEGS, 3),
        "base_xyz": (3,),
        "base_quat": (4,),
    }
    out, at = {}, 0
    for name, shape in shapes.items():
        size = int(np.prod(shape))
        out[name] = (slice(at, at + size), shape)
        at += size
    return out


def tick_width(n_joints: int) -> int:
    """Floats a tick's row holds."""
    return max(sl.stop for sl, _ in tick_layout(n_joints).values())
