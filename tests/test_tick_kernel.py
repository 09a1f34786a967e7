"""The tick kernel's CPG substeps are the oscillator's Euler step, bit for bit (issue 29)."""

from __future__ import annotations

import numpy as np

from hexcpg.cpg.gaits import gait_network
from hexcpg.cpg.kernels import euler_steps, step_single


def test_the_tick_s_substeps_are_step_single_s_euler_steps_bit_for_bit():
    rng = np.random.default_rng(29)
    net = gait_network("tripod")
    W, P = np.array(net.weights, dtype=float), net.rows
    for trial in range(20):
        x = rng.normal(0.0, 2.0, (6, 4))  # both signs: the rectifier's both branches
        F = rng.normal(0.0, 0.5, (6, 2)) if trial % 2 else np.zeros((6, 2))
        x0 = x.copy()
        for substeps in (1, 10):
            ref = x
            for _ in range(substeps):
                ref = step_single(ref, W, P, F, 1e-3, False)
            got = euler_steps(x, W, P, F, 1e-3, substeps)
            assert np.array_equal(got, ref), f"{substeps} substeps: {np.max(np.abs(got - ref))} off"
            assert np.array_equal(x, x0)  # the state it was given is not modified
