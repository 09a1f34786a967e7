"""The one ``--servo-profile F`` option of every command that runs the MuJoCo twin.

Kept apart from :mod:`hexcpg.sim.profile` so that a parser can be built without importing
MuJoCo; the file is read and validated (:func:`hexcpg.sim.profile.load_profile`) before
anything moves.
"""

from __future__ import annotations

import argparse

SERVO_PROFILE_HELP = (
    "servo profile TOML (ramp, damping, friction, armature, backlash, delay, torque scale per servo model; "
    "docs/identify.md) (default: the shipped profile, the twin's constants)"
)


def add_servo_profile_option(p: argparse.ArgumentParser) -> None:
    """Add ``--servo-profile F`` to ``p``."""
    p.add_argument("--servo-profile", metavar="F.toml", default=None, help=SERVO_PROFILE_HELP)
