"""The robot in motion: its description, kinematics, collision model, timing and 3-D certificate."""
