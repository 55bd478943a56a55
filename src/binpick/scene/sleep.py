"""Sleeping objects: a settling pile stops simulating what already rests.

An object whose speed has stayed under the settle threshold for the hold time, and
that touches no moving object, falls asleep: its floating joint is locked, so SAP
drops its velocities, and a collision filter drops its contacts with the fixtures and
with the other sleepers, so the hydroelastic query skips them. A moving object that
touches a sleeper wakes it, and so does a fast one that could reach it before the next
check (it would land on something that cannot give way). Once every object sleeps,
all wake, and the settle goes on at the scenario's own physics until its rest
criterion holds again: that settle alone is judged (``scene.drop``).

Drake 1.51 reads out of bounds when a locked joint coexists with a contact on
geometry of the world body itself, so the fixtures live on bodies welded to it
(``models.register.add_ground``).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role

from binpick.errors import ScenarioError
from binpick.station.builder import Station

# m/s: an object this fast may reach a sleeper between two checks before they touch,
# and land on something that cannot give way; the sleepers within its reach wake first.
FAST_SPEED = 0.1
# m added to that reach (a check period's travel, twice over).
REACH_MARGIN = 0.005


class Sleepers:
    """Which objects of ``scene`` sleep, in the diagram context ``root_context``.
    radii: (N,) m, each object's bounding radius about its origin."""

    def __init__(self, scene: Station, root_context, radii: np.ndarray):
        self.scene, self.root = scene, root_context
        self.radii = np.asarray(radii, float)
        plant = scene.plant
        self.plant_context = plant.GetMyMutableContextFromRoot(root_context)
        inspector = scene.scene_graph.model_inspector()
        self.geometries = [plant.GetCollisionGeometriesForBody(b) for b in scene.bodies]
        self.owner = {g: i for i, gs in enumerate(self.geometries) for g in gs}
        self.fixtures = [g for g in inspector.GetAllGeometryIds(Role.kProximity)
                         if g not in self.owner]
        on_world = [inspector.GetName(g) for g in self.fixtures
                    if inspector.GetFrameId(g) == inspector.world_frame_id()]
        if on_world:  # a locked joint beside them would crash Drake 1.51 (module docstring)
            raise ScenarioError(
                "scene.settle.sleep=True needs every fixture on a body welded to the world; "
                f"collision geometry on the world body itself: {', '.join(on_world)}")
        joint_of = {plant.get_joint(j).child_body().index(): plant.get_joint(j)
                    for j in plant.GetJointIndices()}
        self.joints = [joint_of[b.index()] for b in scene.bodies]
        n = len(scene.bodies)
        self.asleep = np.zeros(n, bool)
        self.quiet_s = np.zeros(n)
        self._filter = None

    @property
    def all_asleep(self) -> bool:
        return bool(self.asleep.all())

    def update(self, p_WO: np.ndarray, speeds: np.ndarray, threshold: float,
               hold_time: float, dt: float) -> None:
        """After ``dt`` s of simulation, with the objects at ``p_WO`` (N, 3) moving at
        ``speeds`` (N,) m/s: wake the
        sleepers a moving object touches or a fast one could reach, and put to sleep the
        objects that have been slower than ``threshold`` for ``hold_time`` s and that
        no moving object touches or could reach."""
        awake = ~self.asleep
        self.quiet_s = np.where(awake & (speeds < threshold), self.quiet_s + dt, 0.0)
        moving = awake & (speeds >= threshold)
        touches_moving = self._touching(moving) | self._in_reach(
            p_WO, awake & (speeds >= FAST_SPEED), speeds, dt)
        wake = self.asleep & touches_moving
        sleep = awake & ~touches_moving & (self.quiet_s >= hold_time - 1e-12)
        if wake.any() or sleep.any():
            self._set(self.asleep & ~wake | sleep)

    def wake_all(self) -> None:
        self._set(np.zeros_like(self.asleep))

    def _in_reach(self, p_WO: np.ndarray, fast: np.ndarray, speeds: np.ndarray,
                  dt: float) -> np.ndarray:
        """(N,) bool: the objects (at ``p_WO``) whose bounding spheres one of the objects
        ``fast`` could reach within two check periods of ``dt`` s at its speed."""
        if not fast.any():
            return np.zeros_like(fast)
        gap = (np.linalg.norm(p_WO[:, None] - p_WO[None, fast], axis=2)
               - self.radii[:, None] - self.radii[None, fast])
        return np.any(gap < 2.0 * dt * speeds[None, fast] + REACH_MARGIN, axis=1)

    def _touching(self, which: np.ndarray) -> np.ndarray:
        """(N,) bool: the objects in contact with one of the objects ``which``."""
        out = np.zeros_like(which)
        if not which.any():
            return out
        scene_graph = self.scene.scene_graph
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(self.root))
        for pair in query.ComputePointPairPenetration():
            a, b = self.owner.get(pair.id_A), self.owner.get(pair.id_B)
            if a is not None and b is not None:
                out[a] |= which[b]
                out[b] |= which[a]
        return out

    def _set(self, asleep: np.ndarray) -> None:
        for i in np.flatnonzero(asleep & ~self.asleep):
            self.joints[i].Lock(self.plant_context)
        for i in np.flatnonzero(self.asleep & ~asleep):
            self.joints[i].Unlock(self.plant_context)
        self.asleep = asleep.copy()
        scene_graph = self.scene.scene_graph
        manager = scene_graph.collision_filter_manager(
            scene_graph.GetMyMutableContextFromRoot(self.root))
        if self._filter is not None:
            manager.RemoveDeclaration(self._filter)
            self._filter = None
        if asleep.any():
            ids = self.fixtures + [g for i in np.flatnonzero(asleep) for g in self.geometries[i]]
            self._filter = manager.ApplyTransient(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
