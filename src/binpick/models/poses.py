"""Validation of poses given by users: a RigidTransform or a (4, 4) matrix."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from binpick.errors import ScenarioError

# Rotation matrices within this of orthonormal (Frobenius norm) are accepted as poses.
ROTATION_TOLERANCE = 1e-6


def as_rigid_transform(X, name: str = "X") -> RigidTransform:
    """``X`` (a RigidTransform or a finite (4, 4) homogeneous matrix) as a RigidTransform;
    ScenarioError, naming ``name``, for anything else."""
    if isinstance(X, RigidTransform):
        return X
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ScenarioError(f"{name} has shape {X.shape} or non-finite entries; expected a finite "
                            "(4, 4) homogeneous transform")
    R = X[:3, :3]
    if (np.linalg.norm(R.T @ R - np.eye(3)) > ROTATION_TOLERANCE or np.linalg.det(R) <= 0
            or not np.allclose(X[3], [0, 0, 0, 1])):
        raise ScenarioError(f"{name} is not a rigid transform; expected an orthonormal rotation "
                            "with det +1 and last row [0, 0, 0, 1]")
    return RigidTransform(RotationMatrix(R), X[:3, 3])
