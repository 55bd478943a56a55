"""Typed scenario schemas: frozen dataclasses with units, validated on load.

Each area's spec is its own module and imports only the errors and the
shared range checks (never models or Drake); ``Scenario`` composes them.
"""

from binpick.spec.execution import BenchmarkSpec, ExecutionSpec
from binpick.spec.grasp import SAMPLERS, GraspConfig
from binpick.spec.learning import LabellingSpec
from binpick.spec.perception import (
    CameraRigSpec,
    CameraSpec,
    CropSpec,
    NoiseSpec,
    NormalSpec,
    PerceptionSpec,
)
from binpick.spec.physics import PhysicsSpec
from binpick.spec.scenario import Scenario
from binpick.spec.scene import BinSpec, FamilySizes, PrimitiveSizes, SceneSpec, SettleSpec
from binpick.spec.selection import ObjectSelection
from binpick.spec.station import ArmSpec, PlannerSpec, StationSpec, TurnoverSpec

__all__ = [
    "SAMPLERS", "ArmSpec", "BenchmarkSpec", "BinSpec", "CameraRigSpec", "CameraSpec", "CropSpec",
    "ExecutionSpec", "FamilySizes", "GraspConfig", "LabellingSpec", "NoiseSpec", "NormalSpec",
    "ObjectSelection",
    "PerceptionSpec", "PhysicsSpec", "PlannerSpec", "PrimitiveSizes", "Scenario", "SceneSpec",
    "SettleSpec", "StationSpec", "TurnoverSpec",
]
