"""The YCB objects: published masses and inertias, the project's collision shapes, and
the poses of drake_models' visual meshes.

Frames follow drake_models' SDFs (+y toward the bottom); every length is in
metres, in the object frame O. The collision geometry is the project's own:
boxes and cylinders where the scan is one, and convex slabs of the scan itself
(``models.mesh_slabs``) where a box would stand proud of what the cameras see.
``binpick.models.objects`` turns these rows into ObjectSpecs.
"""

from __future__ import annotations

from dataclasses import dataclass

from binpick.models.shapes import Shape

MESH_URL = "package://drake_models/ycb/meshes/{}_textured.gltf"
_HALF_PI = 1.57  # the SDFs' own rounding of pi/2 in their visual poses
_ALONG_Y = (-_HALF_PI, 0.0, 0.0)  # turns a cylinder's z axis onto O's y axis


@dataclass(frozen=True)
class YcbObject:
    """One YCB object.

    mass: kg. inertia: principal (Ixx, Iyy, Izz) about the centre of mass, in O, kg m^2.
    collision: the shapes, posed in O. p_OV, rpy_OV: m, rad, the visual mesh's pose in O.
    """

    name: str
    mass: float
    inertia: tuple[float, float, float]
    collision: tuple[Shape, ...]
    p_OV: tuple[float, float, float]
    rpy_OV: tuple[float, float, float]
    description: str

    @property
    def mesh_url(self) -> str:
        return MESH_URL.format(self.name)


def _box(x, y, z, p_OS=(0.0, 0.0, 0.0)) -> Shape:
    return Shape("box", (x, y, z), p_OS)


def _visual_slabs(name: str, slabs: int, p_OV, rpy_OV) -> tuple[Shape, ...]:
    """Convex pieces of the object's visual mesh, posed where the visual is."""
    return tuple(Shape("mesh_slab", (float(k), float(slabs)), p_OV, rpy_OV,
                       mesh=MESH_URL.format(name)) for k in range(1, slabs + 1))


YCB_OBJECTS: tuple[YcbObject, ...] = (
    YcbObject(
        "003_cracker_box", 0.411, (0.001736, 0.001098, 0.002481),
        (_box(0.158, 0.2074, 0.0658),), (-0.014, 0.103, 0.013), (_HALF_PI, -_HALF_PI, 0.0),
        "YCB cracker box, 0.158 x 0.207 x 0.066 m, 0.411 kg"),
    YcbObject(
        "004_sugar_box", 0.514, (0.001418, 0.000455, 0.001699),
        (_box(0.0867, 0.1703, 0.0391),), (-0.018, 0.088, 0.0039), (-0.77, -1.52, 2.36),
        "YCB sugar box, 0.087 x 0.170 x 0.039 m, 0.514 kg"),
    YcbObject(
        "005_tomato_soup_can", 0.349, (0.000402, 0.000200, 0.000402),
        (Shape("cylinder", (0.03185, 0.0999), rpy_OS=_ALONG_Y),),
        (-0.0018, 0.051, -0.084), (_HALF_PI, 0.13, 0.0),
        "YCB tomato soup can, radius 0.032 m, length 0.100 m, 0.349 kg"),
    YcbObject(
        "006_mustard_bottle", 0.603, (0.002009, 0.000633, 0.002302),
        # The scan's own shape in three convex slabs (waist, shoulders, cap): the SDF's
        # box stands up to 25 mm proud of the surface the cameras see.
        _visual_slabs("006_mustard_bottle", 3, (0.0049, 0.092, 0.027), (_HALF_PI, -0.40, 0.0)),
        (0.0049, 0.092, 0.027), (_HALF_PI, -0.40, 0.0),
        "YCB mustard bottle, 0.098 x 0.067 x 0.191 m with its cap, 0.603 kg"),
    YcbObject(
        "009_gelatin_box", 0.097, (0.000050, 0.000072, 0.000108),
        (_box(0.0832, 0.0671, 0.024),), (-0.0029, 0.024, -0.015), (-0.0085, -0.002, 1.34),
        "YCB gelatin box, 0.083 x 0.067 x 0.024 m, 0.097 kg"),
    YcbObject(
        "010_potted_meat_can", 0.370, (0.000317, 0.000421, 0.000533),
        (_box(0.0956, 0.0775, 0.0516),), (0.034, 0.039, 0.025), (_HALF_PI, 0.052, 0.0),
        "YCB potted meat can, 0.096 x 0.078 x 0.052 m, 0.370 kg"),
)

YCB: tuple[str, ...] = tuple(o.name for o in YCB_OBJECTS)
