"""Control: differential-kinematics tracking of the foot targets (thesis Ch. 4.3)."""
