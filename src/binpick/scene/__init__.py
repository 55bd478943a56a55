"""Random cluttered scenes: drop-and-settle (3D and planar) and SceneState."""
