"""ProcessedCloud: the perception pipeline's output and the grasp planner's input."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.errors import ScenarioError
from binpick.io import atomic_write


class CloudStatus(enum.StrEnum):
    """Why a ProcessedCloud is empty (or OK); the values are what files store."""

    OK = "ok"
    NO_DEPTH = "no_depth"  # no camera returned any valid depth
    EMPTY_CROP = "empty_crop"  # points exist, none inside the crop box
    NO_NORMALS = "no_normals"  # cropped points exist, none with enough neighbours
    EMPTY = "empty_cloud"  # no points, and whoever made the cloud gave no reason

    @classmethod
    def of(cls, value, what: str = "cloud status") -> CloudStatus:
        """``value`` as a CloudStatus; ScenarioError naming the allowed values otherwise."""
        try:
            return cls(value)
        except ValueError:
            raise ScenarioError(f"{what} {value!r}; expected one of "
                                f"{', '.join(s.value for s in cls)}") from None


# Files written before perception's "no depth" got its own name (it was "no_points").
_LEGACY_STATUS = {"no_points": CloudStatus.NO_DEPTH}


@dataclass(frozen=True)
class ProcessedCloud:
    """A point cloud with normals, all in frame W.

    xyz: (N, 3) float, metres, points in W.
    normals: (N, 3) float, unit normals in W, each pointing toward the camera that saw it.
    curvature: (N,) float, lambda_min / sum(lambda) of the local covariance (0 = flat).
    camera: (N,) int, index of the source camera (-1 when unknown).
    status: CloudStatus.OK, or why the cloud is empty (a str value is converted;
        ScenarioError if it is not a CloudStatus value).
    """

    xyz: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray = field(default=None)  # type: ignore[assignment]
    camera: np.ndarray = field(default=None)  # type: ignore[assignment]
    status: CloudStatus = CloudStatus.OK

    def __post_init__(self):
        xyz = np.asarray(self.xyz, dtype=float).reshape(-1, 3)
        n = len(xyz)
        normals = np.asarray(self.normals, dtype=float).reshape(-1, 3)
        if len(normals) != n:
            raise ScenarioError(f"cloud has {n} points but {len(normals)} normals; expected equal")
        curvature = (np.zeros(n) if self.curvature is None
                     else np.asarray(self.curvature, dtype=float).reshape(-1))
        camera = (np.full(n, -1, dtype=int) if self.camera is None
                  else np.asarray(self.camera, dtype=int).reshape(-1))
        if len(curvature) != n or len(camera) != n:
            raise ScenarioError(f"cloud has {n} points but {len(curvature)} curvatures and "
                                f"{len(camera)} camera indices; expected equal")
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "normals", normals)
        object.__setattr__(self, "curvature", curvature)
        object.__setattr__(self, "camera", camera)
        object.__setattr__(self, "status", CloudStatus.of(self.status))

    def __len__(self) -> int:
        return len(self.xyz)

    @property
    def empty(self) -> bool:
        return len(self.xyz) == 0

    @classmethod
    def empty_cloud(cls, status: CloudStatus) -> ProcessedCloud:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), status=status)

    def save(self, path) -> Path:
        """Write an ``.npz`` (xyz, normals, curvature, camera, status); OutputError on failure."""
        def write(tmp: Path) -> None:
            with tmp.open("wb") as f:
                np.savez(f, xyz=self.xyz, normals=self.normals, curvature=self.curvature,
                         camera=self.camera, status=np.array(self.status.value))

        return atomic_write(path, write)

    @classmethod
    def load(cls, path) -> ProcessedCloud:
        """Read a cloud written by ``save``; ScenarioError if it is not one."""
        try:
            with np.load(path) as data:
                status = str(data["status"])
                status = CloudStatus.of(_LEGACY_STATUS.get(status, status),
                                        f"cloud file {str(path)!r}: status")
                return cls(data["xyz"], data["normals"], data["curvature"], data["camera"],
                           status)
        except (OSError, KeyError, ValueError) as e:
            raise ScenarioError(f"cloud file {str(path)!r} cannot be read: {e}") from None
