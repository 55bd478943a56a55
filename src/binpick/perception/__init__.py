"""Perception: camera rig, depth to cloud, crop, normals, merge, down-sample."""
