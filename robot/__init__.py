"""The robot: omni kinematics, trajectories, PyBullet simulator, laser scanners, bases, driver."""
