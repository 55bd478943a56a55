"""The all-day run changes its objects (``station.turnover``).

Every ``interval`` simulated seconds the station gets new objects in the bin it
is clearing and loses some from the bin it is filling, so a long run sees many
shapes, as a lab's bin-picking cell does when people add and take away parts.

A plant cannot gain bodies once it is built, so every object that may be added
is in it from the start, parked: held still against gravity
(``station.gravity_hold``) at its own spot far outside the cell, where no camera
sees it and nothing touches it. Adding one lets it go at rest over the freest
part of the source bin, by the scene's re-drop placement. Retiring one parks it
again, and it joins the back of the queue, so a long run reuses the reserve in
turn.

Turnovers happen only while the arm rests at home after an attempt (the
planner's settle mode), never while it holds or plans for an object, so the
planner's next perception sees the change and nothing falls on the arm.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from binpick.models.bins import BinGeometry
from binpick.planning.task_state import Mode
from binpick.scene.drop import drop_over_free_space
from binpick.spec import TurnoverSpec
from binpick.station.gravity_hold import GravityHold

# Where parked objects wait: a row far outside the cell (m, in W), one every PARK_STEP.
PARK_ORIGIN = np.array([20.0, 20.0, 1.0])
PARK_STEP = 1.0
# The bins-of code for a parked object: in neither bin, and not lost either.
PARKED = -2
# m, the vertical gap between added objects as they start (the scene's drop gap is for
# a fresh pile; this one only keeps them apart).
ADD_GAP = 0.01


@dataclass(frozen=True)
class TurnoverEvent:
    """One turnover: the objects (indices) added to ``source`` and retired from the other
    bin at simulated time ``t``."""

    t: float
    source: int
    added: tuple[int, ...]
    retired: tuple[int, ...]


class Turnover:
    """Parks the reserve, and adds and retires objects on schedule.

    bodies: every object body of the plant, the ones ``hold`` holds; those from
    ``first_reserve`` on are the reserve, parked at the start. radii: (N,) m, each
    object's bounding radius. capacity: the source bin gets no more objects than this.
    The methods take the diagram's root context.
    """

    def __init__(self, spec: TurnoverSpec, plant, hold: GravityHold, bodies,
                 radii: np.ndarray, first_reserve: int, bins: tuple[BinGeometry, BinGeometry],
                 capacity: int, rng: np.random.Generator):
        self.spec, self.plant, self.hold, self.bodies = spec, plant, hold, list(bodies)
        self.radii, self.bins, self.capacity, self.rng = np.asarray(radii), bins, capacity, rng
        self.queue: deque[int] = deque(range(first_reserve, len(self.bodies)))
        self.parked = np.zeros(len(self.bodies), bool)
        self.next_t = spec.interval

    def park_pose(self, i: int) -> RigidTransform:
        return RigidTransform(PARK_ORIGIN + [PARK_STEP * i, 0.0, 0.0])

    def park_reserve(self, context) -> None:
        """Park every reserve object (before the simulation starts)."""
        for i in self.queue:
            self._park(context, i)
        self.hold.set_held(context, self.parked)

    def due(self, t: float, mode: Mode) -> bool:
        """A turnover is due at ``t`` and the arm is at home between attempts."""
        return self.spec.on and t >= self.next_t - 1e-9 and mode is Mode.SETTLE

    def apply(self, context, where: np.ndarray, source: int, t: float
              ) -> TurnoverEvent | None:
        """Retire from the target bin, then add to ``source``; ``where`` (N,) is each
        object's bin (0, 1, -1 lost, PARKED) now. None if nothing could change (the next
        one is still an interval later)."""
        self.next_t = t + self.spec.interval
        target = 1 - source
        in_target = np.flatnonzero(where == target)
        retired = tuple(int(i) for i in self.rng.permutation(in_target)[:self.spec.retire])
        for i in retired:
            self._park(context, i)
            self.queue.append(i)
        room = max(self.capacity - int(np.sum(where == source)), 0)
        n_add = min(self.spec.add, room, len(self.queue))
        added = tuple(self.queue.popleft() for _ in range(n_add))
        if added:
            self._drop(context, np.array(added), where == source, self.bins[source])
        self.hold.set_held(context, self.parked)
        return TurnoverEvent(t, source, added, retired) if added or retired else None

    def _park(self, context, i: int) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        body = self.bodies[i]
        self.plant.SetFreeBodyPose(plant_context, body, self.park_pose(i))
        self.plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())
        self.parked[i] = True

    def _drop(self, context, which: np.ndarray, occupied: np.ndarray,
              bin_: BinGeometry) -> None:
        """Start objects ``which`` at rest over the freest part of ``bin_``, above the
        objects (``occupied`` mask) already in it."""
        drop_over_free_space(self.plant, self.plant.GetMyMutableContextFromRoot(context),
                             self.bodies, self.radii, which, np.flatnonzero(occupied), bin_,
                             self.rng, ADD_GAP)
        self.parked[which] = False
