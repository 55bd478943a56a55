"""PhysicsSpec: every simulator parameter of a physics run (SI units)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from binpick.errors import ScenarioError
from binpick.spec.checks import nonneg, positive

ContactModel = Literal["hydroelastic", "point", "hydroelastic_with_fallback"]
ContactApproximation = Literal["sap", "lagged", "similar", "tamsi"]


@dataclass(frozen=True)
class PhysicsSpec:
    """Simulator parameters for every physics run (SI units).

    time_step: s, the discrete MultibodyPlant period.
    contact_model: "hydroelastic_with_fallback" uses hydroelastic where both
        geometries support it and point contact elsewhere.
    discrete_contact_approximation: SAP-family ("sap", "lagged", "similar") or "tamsi".
    static_friction, dynamic_friction: Coulomb coefficients for every geometry.
    hydroelastic_modulus: Pa, for compliant object geometry.
    hunt_crossley_dissipation: s/m, contact damping.
    relaxation_time: s, SAP's linear-dissipation time scale.
    point_stiffness: N/m, the point-contact penalty stiffness.
    angular_damping: N m s, on each object's free (or planar) joint; it stands in
        for rolling resistance so that round objects come to rest.
    mass_scale: multiplies every object's mass and inertia.
    masses: kg, per object name, overriding the library mass.
    """

    time_step: float = 2e-3
    contact_model: ContactModel = "hydroelastic_with_fallback"
    discrete_contact_approximation: ContactApproximation = "sap"
    static_friction: float = 0.9
    dynamic_friction: float = 0.7
    hydroelastic_modulus: float = 5e7
    hunt_crossley_dissipation: float = 5.0
    relaxation_time: float = 0.05
    point_stiffness: float = 2e5
    angular_damping: float = 1e-3
    mass_scale: float = 1.0
    masses: dict[str, float] = field(default_factory=dict)

    def validate(self, path: str = "physics") -> None:
        positive(self.time_step, f"{path}.time_step")
        nonneg(self.static_friction, f"{path}.static_friction")
        nonneg(self.dynamic_friction, f"{path}.dynamic_friction")
        if self.dynamic_friction > self.static_friction:
            raise ScenarioError(
                f"{path}.dynamic_friction={self.dynamic_friction} exceeds "
                f"static_friction={self.static_friction}; expected dynamic <= static"
            )
        positive(self.hydroelastic_modulus, f"{path}.hydroelastic_modulus")
        nonneg(self.hunt_crossley_dissipation, f"{path}.hunt_crossley_dissipation")
        nonneg(self.relaxation_time, f"{path}.relaxation_time")
        positive(self.point_stiffness, f"{path}.point_stiffness")
        nonneg(self.angular_damping, f"{path}.angular_damping")
        positive(self.mass_scale, f"{path}.mass_scale")
        for name, mass in self.masses.items():
            positive(mass, f"{path}.masses.{name}")
