"""The Dynamixel AX-12A as MuJoCo models it (Table 2.1 and ROBOTIS's e-manual).

A position actuator ``tau = kp (q_cmd - q)``, clipped to the stall torque, acts on a
joint whose viscous damping is chosen so that the stall torque balances it at the
no-load speed: ``damping = stall / no_load``. So an unloaded servo tops out at 59 rpm
and a loaded one is slower, as a DC motor's torque-speed line says. Commands and
position readings are quantised to the servo's 0.29 deg ticks.
"""

from __future__ import annotations

import numpy as np

from ..ax12a import AX12A_NO_LOAD_SPEED_RAD_S, AX12A_RESOLUTION_RAD, AX12A_STALL_TORQUE_NM

# Chosen (docs/thesis-notes.md, P1): the AX-12A's default compliance slope of 32 ramps
# the torque to its limit over ~ +-8 deg of error; kp = 1.5 N m / 0.15 rad = 10 N m/rad.
SERVO_KP_NM_PER_RAD = 10.0
# Back-EMF as viscous damping: the stall torque is used up at the no-load speed.
SERVO_DAMPING_NM_S = AX12A_STALL_TORQUE_NM / AX12A_NO_LOAD_SPEED_RAD_S  # 0.243
# Reflected rotor inertia: a ~1e-7 kg m^2 coreless rotor through the 254:1 gear train
# (Table 2.1) is ~6e-3 kg m^2; 5e-3 is used (an estimate; ROBOTIS publishes none).
SERVO_ARMATURE_KG_M2 = 5e-3
# Gear-train friction, a small fraction of the stall torque.
SERVO_FRICTION_NM = 0.02


def quantise(q: np.ndarray, zero: np.ndarray) -> np.ndarray:
    """Joint angles as the servo can command or report them: whole ticks about ``zero``."""
    return zero + np.round((np.asarray(q) - zero) / AX12A_RESOLUTION_RAD) * AX12A_RESOLUTION_RAD
