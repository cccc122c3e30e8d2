"""Motion: inverse kinematics, base path planning and following, collision-checked arm motion."""
