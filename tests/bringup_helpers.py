"""The emulated owner of issue 25's tests: what a person does for a calibration prompt, read
from its words and the robot's geometry (not from the procedure's own sign rule)."""

import math
import re

import numpy as np

from hexcpg.kinematics.body import foot_positions
from hexcpg.legs import LEG_NAMES

HAND_MOVE_DEG = 15.0


def owner_pose(robot, q_ref, text, move_deg=HAND_MOVE_DEG):
    """(leg, joint angles) the owner holds for prompt ``text``: the reference pose, or it with the
    joint named moved ``move_deg`` the way the words say (the foot up, forward or outwards)."""
    leg = LEG_NAMES.index(re.search(r"(?:Hold|Put|Move) ([LR]\d)", text).group(1))
    q = q_ref.copy()
    move = re.search(r"joint (\d) by hand .* the way that (lifts|moves the foot forward|moves the foot outwards)", text)
    if move:
        j, words = int(move.group(1)) - 1, move.group(2)
        axis = {"lifts": np.array([0.0, 0.0, 1.0]), "moves the foot forward": np.array([1.0, 0.0, 0.0])}.get(
            words, robot.mount_rot[leg][:, 0]
        )
        step = math.radians(HAND_MOVE_DEG)

        def gain(sign):
            trial = q.copy()
            trial[j] += sign * step
            return float(foot_positions(robot, np.tile(trial, (len(LEG_NAMES), 1)))[leg] @ axis)

        q[j] += max((1, -1), key=gain) * math.radians(move_deg)
    return leg, q
