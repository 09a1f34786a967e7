"""A Dynamixel servo as MuJoCo models it (Table 2.1 and ROBOTIS's e-manual), each in its own
model's figures (the catalogue, :mod:`hexcpg.servos`).

A position actuator ``tau = kp (q_cmd - q)``, clipped to the model's stall torque, acts on a
joint whose viscous damping is chosen so that the stall torque balances it at the no-load
speed: ``damping = stall / no_load`` (:mod:`hexcpg.sim.model`). So an unloaded AX-12A tops out
at 59 rpm and a loaded one is slower, as a DC motor's torque-speed line says. Commands and
position readings are whole ticks of the model (:class:`hexcpg.sim.backend.MujocoBackend`).
"""

from __future__ import annotations

import numpy as np

# Chosen (docs/thesis-notes.md, P1): the AX-12A's default compliance slope of 32 ramps the torque
# to its limit over ~ +-8 deg of error. Every servo's gain is its stall torque over this ramp:
# 1.5 N m / 0.15 rad = 10 N m/rad for the AX-12A (the servo profile's ramp_rad, its default).
SERVO_RAMP_RAD = 0.15
# Reflected rotor inertia: a ~1e-7 kg m^2 coreless rotor through the 254:1 gear train
# (Table 2.1) is ~6e-3 kg m^2; 5e-3 is used (an estimate; ROBOTIS publishes none).
SERVO_ARMATURE_KG_M2 = 5e-3
# Gear-train friction, a small fraction of the stall torque.
SERVO_FRICTION_NM = 0.02


class CommandShaper:
    """What a servo does to a command before its motor acts on it: a delay and gear play.

    ``delay_ticks`` (6, n): the command takes effect this many control ticks late (a
    fraction interpolates between two ticks' commands, so the delay is continuous).
    ``backlash_rad`` (6, n): the gear's dead band as a play operator on the delayed
    command: the output's target follows it only once it has moved ``backlash_rad / 2``
    past the target, so a reversal is lost motion of ``backlash_rad`` (docs/identify.md).
    """

    def __init__(self, delay_ticks: np.ndarray, backlash_rad: np.ndarray):
        self.delay = np.asarray(delay_ticks, dtype=float)
        self.half_play = 0.5 * np.asarray(backlash_rad, dtype=float)
        self._whole = np.floor(self.delay).astype(int)
        self._frac = self.delay - self._whole
        self._depth = int(self._whole.max()) + 2
        self._buf = np.zeros((self._depth, *self.delay.shape))
        self._head = 0
        self._target = np.zeros(self.delay.shape)

    @property
    def active(self) -> bool:
        return bool(np.any(self.delay > 0) or np.any(self.half_play > 0))

    def reset(self, q: np.ndarray) -> None:
        """Every queued command and the play's target at ``q`` (6, n): the servo has held it."""
        self._buf[:] = q
        self._target = np.array(q, dtype=float)

    def shape(self, q: np.ndarray) -> np.ndarray:
        """Queue this tick's command (6, n) rad; return the target the motor acts on now."""
        self._head = (self._head + 1) % self._depth
        self._buf[self._head] = q
        rows = np.arange(self.delay.shape[0])[:, None], np.arange(self.delay.shape[1])[None, :]
        late = self._buf[(self._head - self._whole) % self._depth, rows[0], rows[1]]
        later = self._buf[(self._head - self._whole - 1) % self._depth, rows[0], rows[1]]
        delayed = (1.0 - self._frac) * late + self._frac * later
        self._target = np.clip(self._target, delayed - self.half_play, delayed + self.half_play)
        return self._target.copy()
