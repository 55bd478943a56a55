"""Two primitives pressed together: the smallest scene, to show a contact model's
contacts and forces (``binpick contact``)."""

from __future__ import annotations

from pydrake.math import RigidTransform

from binpick.errors import ScenarioError
from binpick.models.objects import ObjectSpec
from binpick.models.shapes import Shape
from binpick.spec import PhysicsSpec, Scenario
from binpick.station.builder import StationBuilder

# Fixed demo sizes (m) so the `contact` command's output is reproducible.
DEMO_SIZES = {"box": (0.1, 0.1, 0.1), "sphere": (0.05,), "cylinder": (0.05, 0.1),
              "capsule": (0.04, 0.08), "ellipsoid": (0.06, 0.05, 0.04)}
SHAPE_CHOICES = tuple(DEMO_SIZES)
DEMO_DENSITY = 500.0  # kg/m^3
CONTACT_ARROWS = 50.0  # N per metre of drawn contact-force arrow


def _demo_object(kind: str):
    shape = Shape(kind, DEMO_SIZES[kind])
    mass = DEMO_DENSITY * shape.volume
    return ObjectSpec(kind, mass, shape.inertia(mass), (shape,))


def _half_height(kind: str) -> float:
    """m, from the shape's centre to its top (and bottom), axis-aligned."""
    return float(Shape(kind, DEMO_SIZES[kind]).half_extents[2])


def contact_demo(shapes, model: str = "hydroelastic", depth: float = 0.005, meshcat=None):
    """Shape 0 welded at the origin, shape 1 resting into it by ``depth`` (m); returns the
    evaluated ContactResults and the diagram (published to ``meshcat`` if given)."""
    if len(shapes) != 2 or any(s not in SHAPE_CHOICES for s in shapes):
        raise ScenarioError(f"shapes={list(shapes)}; expected two of {', '.join(SHAPE_CHOICES)}")
    # The station's plant evaluates outputs from the current state (unsampled ports),
    # so contact results need no step.
    sb = StationBuilder(Scenario(physics=PhysicsSpec(contact_model=model)), bins=False,
                        ground=False)
    sb.add_fixed_object(_demo_object(shapes[0]), "fixed", RigidTransform())
    b = sb.add_objects([_demo_object(shapes[1])], names=["free"])[0]
    sb.finalize()
    if meshcat is not None:
        sb.add_meshcat(meshcat, contact_arrows=CONTACT_ARROWS)
    station = sb.build()
    plant, diagram = station.plant, station.diagram
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    # Deeper than the thinner shape is tall, the free one is through or past the fixed one:
    # no contact, not a measured penetration.
    deepest = 2.0 * min(_half_height(shapes[0]), _half_height(shapes[1]))
    if not 0.0 <= depth < deepest:
        raise ScenarioError(f"depth={depth} m; expected a penetration in [0, {deepest:.3f}) m, "
                            f"less than the thinner shape's height")
    z = _half_height(shapes[0]) + _half_height(shapes[1]) - depth
    plant.SetFreeBodyPose(plant_context, b, RigidTransform([0.0, 0.0, z]))
    results = plant.get_contact_results_output_port().Eval(plant_context)
    if meshcat is not None:
        diagram.ForcedPublish(context)
    return results, diagram
