"""Scenario: the root of a scenario file, composed of every area's spec."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from binpick.errors import ScenarioError
from binpick.seeds import Stream, generator
from binpick.spec.execution import BenchmarkSpec, ExecutionSpec
from binpick.spec.grasp import GraspConfig
from binpick.spec.learning import LabellingSpec
from binpick.spec.perception import PerceptionSpec
from binpick.spec.physics import PhysicsSpec
from binpick.spec.scene import SceneSpec
from binpick.spec.station import StationSpec


@dataclass(frozen=True)
class Scenario:
    """The root of a scenario file. ``seed`` feeds every random draw."""

    name: str = "default"
    description: str = ""
    seed: int = 0
    scene: SceneSpec = field(default_factory=SceneSpec)
    physics: PhysicsSpec = field(default_factory=PhysicsSpec)
    perception: PerceptionSpec = field(default_factory=PerceptionSpec)
    execution: ExecutionSpec = field(default_factory=ExecutionSpec)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    benchmark: BenchmarkSpec = field(default_factory=BenchmarkSpec)
    station: StationSpec = field(default_factory=StationSpec)
    labelling: LabellingSpec = field(default_factory=LabellingSpec)

    def validate(self) -> Scenario:
        if self.seed < 0:
            raise ScenarioError(f"seed={self.seed}; expected a non-negative integer")
        self.scene.validate()
        self.physics.validate()
        self.perception.validate()
        self.execution.validate()
        self.grasp.validate()
        self.benchmark.validate()
        self.station.validate()
        self.labelling.validate()
        return self

    def rng(self, stream: Stream, *more: int) -> np.random.Generator:
        """The Generator of one named stream of this scenario's seed (see binpick.seeds)."""
        return generator(self.seed, stream, *more)
