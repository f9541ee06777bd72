"""Robot models (MJCF fragments) and their kinematics, one module per robot."""
