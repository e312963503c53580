"""The robot: omni kinematics, trajectories, the PyBullet simulator, laser scanners, bases, wheel driver."""
