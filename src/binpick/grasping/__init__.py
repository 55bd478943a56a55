"""Grasp selection on an unsegmented point cloud: cost, samplers, scoring.

Modules: ``boxes`` (oriented boxes and exact separating-axis tests), ``cells``
(the cloud's spatial hash: voxel cells with centroid and radius), ``cost`` (the
vectorised antipodal cost and its CostReason), ``samplers`` (antipodal,
ray-cast, curvature), ``scoring`` (batch scoring, ranking, top-K, PlanStatus)
and ``synthetic`` (analytic clouds from object geometry). The gripper's
dimensions are ``models.gripper``, the configuration ``spec.grasp``.
"""
