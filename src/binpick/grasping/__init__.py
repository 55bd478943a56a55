"""Grasp selection on an unsegmented point cloud: gripper geometry, cost, samplers, scoring.

Modules: ``gripper`` (WSG 50 dimensions, frame G), ``spec`` (GraspConfig),
``boxes`` (oriented boxes and exact separating-axis tests), ``cost`` (the
vectorised antipodal cost), ``samplers`` (antipodal, ray-cast, curvature),
``scoring`` (batch scoring, ranking, top-K), ``synthetic`` (analytic clouds
from object geometry), ``viewer`` (Meshcat drawing) and ``commands`` (CLI).
"""
