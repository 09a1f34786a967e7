"""The twin learns the robot (issue 28): identify the servos from a log, and the sim-to-real gap.

* :mod:`.replay` — a telemetry log's commands replayed through the MuJoCo twin under a servo
  profile (:mod:`hexcpg.sim.profile`), with the log checked first (measured joints, length, joints).
* :mod:`.loads` — a first guess of each servo's gain and delay from the loads, without physics.
* :mod:`.fit` — :func:`.fit.identify`: bounded least squares over replays, each estimate with its
  uncertainty, and the keys the log could not excite.
* :mod:`.compare` — two logs of the same commands side by side (``hexcpg compare``).

Built on :mod:`hexcpg.sim`; nothing imports it but :mod:`hexcpg.cli` (and the benchmark).
"""
