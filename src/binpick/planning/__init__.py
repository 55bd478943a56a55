"""Motion and task planning: keyframes, trajectories, the floating rig's grasp motion."""
