"""Drake diagrams: the physics plant and the stations built on it."""
