"""SceneState: a settled scene, its quality report, and exact save/load.

Poses are stored as 4x4 homogeneous matrices X_WO (metres, in W). Floats
are written with Python's round-trip repr, so a saved scene loads back to
bit-identical poses.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from binpick.errors import ScenarioError
from binpick.io import write_text
from binpick.loader import from_dict, to_dict
from binpick.models.objects import ObjectSpec
from binpick.models.user_objects import library_folder
from binpick.spec import Scenario
from binpick.spec.checks import short
from binpick.yamlfile import load_yaml


class SceneStatus(enum.StrEnum):
    """A scene's quality verdict (the first failing check, in this order)."""

    BLEW_UP = "blew_up"
    OUTSIDE = "outside_bin"
    NOT_SETTLED = "not_settled"
    PENETRATION = "penetration"
    OK = "ok"




def check_mesh_url(url: str, folder: Path, path: str) -> None:
    """ScenarioError unless ``url`` is a ``package://`` URL, or a file (``file://`` URL or
    path) inside ``folder`` or the user's object library (symbolic links followed)."""
    if url.startswith("package://"):
        return
    target = Path(url[len("file://"):] if url.startswith("file://") else url).resolve()
    for trusted in (Path(folder), library_folder()):
        if target.is_relative_to(trusted.resolve()):
            return
    raise ScenarioError(f"{path}={short(url)}: a scene file's meshes must be package:// URLs, "
                        f"files in its own folder {str(folder)!r} or in the object library "
                        f"{str(library_folder())!r}; pass --allow-local-meshes to read other "
                        f"local files")


# A rotation block farther than this from orthonormal (any entry of R^T R - I) is not
# a pose: a scaled rotation would silently distort every rendered cloud.
ORTHONORMAL_TOLERANCE = 1e-6


def check_poses(X: np.ndarray, path: str) -> None:
    """ScenarioError naming the first of the (N, 4, 4) poses ``X`` that is not a rigid
    transform: non-finite, a bottom row other than [0, 0, 0, 1], or a rotation block
    that is not orthonormal with determinant +1."""
    X = np.asarray(X, float).reshape(-1, 4, 4)
    finite = np.all(np.isfinite(X), axis=(1, 2))
    bottom = np.all(X[:, 3] == [0.0, 0.0, 0.0, 1.0], axis=1)
    # Entries past 1 cannot be a rotation's (and squared, a huge one overflows): zeroed,
    # they fail the orthonormality test below.
    sane = finite & np.all(np.abs(np.nan_to_num(X[:, :3, :3])) <= 2.0, axis=(1, 2))
    R = np.where(sane[:, None, None], X[:, :3, :3], 0.0)
    error = np.max(np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)), axis=(1, 2))
    rotation = (error <= ORTHONORMAL_TOLERANCE) & (np.linalg.det(R) > 0)
    for bad, what in ((~finite, "holds NaN or infinite values"),
                      (~bottom, "has a bottom row other than [0, 0, 0, 1]"),
                      (~rotation, "has a rotation block that is not a rotation (orthonormal, "
                                  "determinant +1)")):
        if np.any(bad):
            raise ScenarioError(f"{path}[{int(np.argmax(bad))}] {what}; expected a pose")


@dataclass(frozen=True)
class QualityReport:
    """How good a settled pile is.

    at_rest: every object stayed below the speed threshold for the hold time.
    inside_bin: every object's origin is within the receiving bin's inner walls,
        above its floor.
    max_penetration: m, the deepest point-pair penetration (SceneGraph query).
    lost: indices of objects that left the bin (or the world).
    blew_up: the simulation produced a non-finite state, an object left the
        world, or the solver failed; ``reason`` says which.
    max_speed: m/s, the largest object speed at the end.
    redropped: indices of objects that ended outside, or pressed in too deep, after a
        settle and were dropped again over free space in the bin; redrop_rounds: how
        many re-drops it took.
    """

    at_rest: bool
    inside_bin: bool
    max_penetration: float
    lost: tuple[int, ...] = ()
    blew_up: bool = False
    max_speed: float = 0.0
    reason: str = ""
    max_penetration_allowed: float = 0.002
    redropped: tuple[int, ...] = ()
    redrop_rounds: int = 0

    @property
    def status(self) -> SceneStatus:
        if self.blew_up:
            return SceneStatus.BLEW_UP
        if not self.inside_bin or self.lost:
            return SceneStatus.OUTSIDE
        if not self.at_rest:
            return SceneStatus.NOT_SETTLED
        if self.max_penetration > self.max_penetration_allowed:
            return SceneStatus.PENETRATION
        return SceneStatus.OK

    @property
    def passed(self) -> bool:
        return self.status == SceneStatus.OK


@dataclass(frozen=True)
class SceneTimings:
    """Wall-clock seconds to build and simulate, and simulated seconds."""

    build_wall: float = 0.0
    simulate_wall: float = 0.0
    sim_time: float = 0.0

    @property
    def total_wall(self) -> float:
        return self.build_wall + self.simulate_wall


@dataclass
class SceneState:
    """A generated scene.

    X_WO: (N, 4, 4) float, metres, pose of each object frame O in W.
    q_planar: (N, 3) PlanarJoint positions (x, z, theta) for planar scenes, else None.
    """

    scenario: Scenario
    objects: list[ObjectSpec]
    X_WO: np.ndarray
    quality: QualityReport
    timings: SceneTimings = field(default_factory=SceneTimings)
    q_planar: np.ndarray | None = None

    @property
    def seed(self) -> int:
        return self.scenario.seed

    @property
    def planar(self) -> bool:
        return self.scenario.scene.planar

    def __len__(self) -> int:
        return len(self.objects)

    def without(self, indices) -> SceneState:
        """The same scene without the objects ``indices`` (poses of the rest unchanged)."""
        drop = set(indices)
        keep = [i for i in range(len(self)) if i not in drop]
        return replace(self, objects=[self.objects[i] for i in keep],
                       X_WO=np.asarray(self.X_WO)[keep].copy())

    def to_dict(self) -> dict:
        return {
            "format": "binpick.SceneState/1",
            "seed": self.seed,
            "scenario": to_dict(self.scenario),
            "objects": [to_dict(o) for o in self.objects],
            "X_WO": [[[float(v) for v in row] for row in X] for X in self.X_WO],
            "q_planar": None if self.q_planar is None else self.q_planar.tolist(),
            "quality": {**to_dict(self.quality), "status": self.quality.status.value},
            "timings": to_dict(self.timings),
        }

    def save(self, path: str | Path) -> Path:
        """Write YAML (``.yaml``/``.yml``) or JSON (any other suffix)."""
        path = Path(path)
        data = self.to_dict()
        if path.suffix in (".yaml", ".yml"):
            text = yaml.safe_dump(data, sort_keys=False, width=120)
        else:
            text = json.dumps(data, indent=1)
        return write_text(path, text)

    @classmethod
    def from_dict(cls, data: dict) -> SceneState:
        if not isinstance(data, dict) or data.get("format") != "binpick.SceneState/1":
            raise ScenarioError("not a binpick SceneState file (expected format: "
                                "binpick.SceneState/1)")
        try:
            objects = [from_dict(ObjectSpec, o, f"objects[{i}]").validate(f"objects[{i}]")
                       for i, o in enumerate(data["objects"])]
            X_WO = np.array(data["X_WO"], dtype=float).reshape(len(objects), 4, 4)
            check_poses(X_WO, "X_WO")
            quality = dict(data["quality"])
            quality.pop("status", None)
            scenario = from_dict(Scenario, data["scenario"], "scenario").validate()
            q = data.get("q_planar")
            q_planar = None if q is None else np.array(q, dtype=float)
            if scenario.scene.planar and (q_planar is None or q_planar.shape != (len(objects), 3)
                                          or not np.all(np.isfinite(q_planar))):
                raise ScenarioError(f"q_planar={short(q)}: a planar scene needs finite (x, z, "
                                    f"theta) for each of its {len(objects)} objects")
            if not scenario.scene.planar and q_planar is not None:
                raise ScenarioError("q_planar is given but scenario.scene.planar is false; "
                                    "expected no planar coordinates in a 3D scene")
            return cls(
                scenario=scenario,
                objects=objects,
                X_WO=X_WO,
                quality=from_dict(QualityReport, quality, "quality"),
                timings=from_dict(SceneTimings, data.get("timings", {}), "timings"),
                q_planar=q_planar,
            )
        except (KeyError, ValueError, TypeError) as e:
            if isinstance(e, ScenarioError):
                raise
            raise ScenarioError(f"malformed SceneState: {e}") from None

    @classmethod
    def load(cls, path: str | Path, allow_local_meshes: bool = False) -> SceneState:
        """Read a scene file. Its visual meshes must be ``package://`` URLs or files in the
        scene file's own folder (a mesh's buffers end up inside shared HTML replays, so a
        scene file must not reach elsewhere on the disk) unless ``allow_local_meshes``."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise ScenarioError(f"scene file {str(path)!r} cannot be read: {e.strerror}") from None
        state = cls.from_dict(load_yaml(text, f"scene file {str(path)!r}"))  # JSON is YAML
        if not allow_local_meshes:
            for i, o in enumerate(state.objects):
                if o.visual is not None:
                    check_mesh_url(o.visual.url, path.parent, f"objects[{i}].visual.url")
                for k, shape in enumerate(o.collision):
                    if shape.mesh:
                        check_mesh_url(shape.mesh, path.parent,
                                       f"objects[{i}].collision[{k}].mesh")
        return state
