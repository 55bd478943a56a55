"""A System that holds chosen free bodies still against gravity.

The all-day run keeps objects in reserve, out of the cell (``experiments.turnover``).
A body at rest on which an external force exactly cancels its weight, applied at
its centre of mass, stays where it is: that is how a reserve object waits, with no
contact and no change to the plant. (Drake's joint locking would do the same, but
stepping a plant with a locked joint crashes once any contact involves a body
welded to the world, Drake issue #24773, open in 1.51.)

Which bodies are held is the System's abstract state, so it lives in the Context
and a run repeats bit for bit; the forces are recomputed only when it changes.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem


class GravityHold(LeafSystem):
    """Outputs, on ``forces``, minus the weight of every held body among ``bodies``,
    applied at its centre of mass; connect it to the plant's applied spatial force
    input."""

    def __init__(self, plant, bodies):
        super().__init__()
        g_W = plant.gravity_field().gravity_vector()
        self._bodies = [(b.index(), b.default_com(), -b.default_mass() * g_W) for b in bodies]
        self._held = self.DeclareAbstractState(AbstractValue.Make((False,) * len(bodies)))
        self.DeclareAbstractOutputPort(
            "forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[float]()]),
            self._calc, prerequisites_of_calc={self.abstract_state_ticket(self._held)})

    def held(self, context) -> np.ndarray:
        """(N,) bool, from this System's own context."""
        return np.array(context.get_abstract_state(self._held).get_value(), bool)

    def set_held(self, root_context, held: np.ndarray) -> None:
        """Hold the bodies where ``held`` (N,) is true, from the next step on."""
        context = self.GetMyMutableContextFromRoot(root_context)
        context.get_mutable_abstract_state(self._held).set_value(
            tuple(bool(h) for h in held))

    def _calc(self, context, out) -> None:
        forces = []
        for held, (index, p_BoBcm_B, f_W) in zip(self.held(context), self._bodies):
            if held:
                force = ExternallyAppliedSpatialForce_[float]()
                force.body_index = index
                force.p_BoBq_B = p_BoBcm_B
                force.F_Bq_W = SpatialForce(np.zeros(3), f_W)
                forces.append(force)
        out.set_value(forces)


def add_gravity_hold(builder, plant, bodies) -> GravityHold:
    """A GravityHold for ``bodies``, wired to ``plant`` (after Finalize)."""
    hold = builder.AddSystem(GravityHold(plant, bodies))
    hold.set_name("gravity_hold")
    builder.Connect(hold.get_output_port(), plant.get_applied_spatial_force_input_port())
    return hold
