"""Physics: the robot in MuJoCo, its scenes, sensors, the closed-loop walk and video."""
