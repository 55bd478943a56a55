"""MultibodyPlant set-up from a scenario's PhysicsSpec."""

from __future__ import annotations

from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from binpick.spec import PhysicsSpec


def plant_config(physics: PhysicsSpec) -> MultibodyPlantConfig:
    """The Drake plant configuration for ``physics`` (discrete; SAP family by default)."""
    return MultibodyPlantConfig(
        time_step=physics.time_step,
        contact_model=physics.contact_model,
        discrete_contact_approximation=physics.discrete_contact_approximation,
        # Outputs are evaluated on demand, not latched every step: cheaper for us.
        use_sampled_output_ports=False,
    )


def add_plant(builder: DiagramBuilder, physics: PhysicsSpec):
    """Add a MultibodyPlant and SceneGraph to ``builder``; returns (plant, scene_graph)."""
    return AddMultibodyPlant(plant_config(physics), builder)
