"""Contact mechanics: spatial forces, friction and wrench cones, force closure, equilibrium."""
