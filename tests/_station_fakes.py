"""Shared set-up for the task-planner tests: a scripted arm and scripted grasps, with
the planner alone in a Simulator (no physics)."""

import numpy as np
from pydrake.systems.analysis import Simulator

from binpick.loader import load_scenario, replace_path
from binpick.models.bins import station_bins
from binpick.planning.arm_planner import PlanFailure, PlannedMotion
from binpick.planning.grasp_selector import BinSurface, GraspSelection
from binpick.planning.motion import MotionBuilder

HOME = np.array([-0.785, 0.1, 0.0, -1.7, 0.0, 1.35, 0.0])
Q_OPEN = 0.05
PLACE_Q = HOME + 0.3  # a place the scripted arm (which stays at HOME) falls behind on


class FakeArm:
    """Plans instantly: a pick is a transit to HOME, then approach, close, lift, carry,
    release, home, each about 0.2 s; pushes and the way home are 0.5 s holds.
    ``reachable``: picks plan; ``pushable``: pushes plan; ``place``: picks go down to
    place the object (a move to PLACE_Q) before the release."""

    def __init__(self, reachable=True, pushable=True, place=False):
        self.home, self.q_open = HOME, Q_OPEN
        self.reachable, self.pushable, self.place = reachable, pushable, place
        self.calls = []

    def _builder(self, t, q):
        return MotionBuilder(t, q, Q_OPEN, v_limit=np.ones(7))

    def pick(self, t, q, X_WG, target, p_drop_W, rng, surface_z=None, pile_top_z=None):
        self.calls.append("pick")
        if not self.reachable:
            return PlannedMotion(None, PlanFailure.IK, "scripted")
        b = self._builder(t, q)
        b.joint_move("transit", [HOME])
        b.hold("approach", 0.2)
        b.fingers("close", -0.02, speed=1.0, settle=0.2)
        for name in ("lift", "carry"):
            b.hold(name, 0.2)
        if self.place:
            b.joint_move("place", [PLACE_Q])
        b.fingers("release", Q_OPEN, speed=1.0, settle=0.1)
        if self.place:
            b.joint_move("retreat", [HOME])
        b.hold("home", 0.2)
        return PlannedMotion(b.build())

    def release_on_contact(self, motion, t, q):
        self.calls.append("release_on_contact")
        b = self._builder(t, q)
        b.fingers("release", Q_OPEN, speed=1.0, settle=0.1)
        b.joint_move("retreat", [HOME])
        b.hold("home", 0.2)
        return b.build()

    def push(self, t, q, stroke, rng, opening=None):
        self.calls.append("push")
        if not self.pushable:
            return PlannedMotion(None, PlanFailure.NO_PATH, "scripted")
        b = self._builder(t, q)
        b.hold("sweep", 0.5)
        return PlannedMotion(b.build())

    def go_home(self, t, q, opening, came_along=None):
        self.calls.append("home")
        b = self._builder(t, q)
        b.hold("home", 0.5)
        return PlannedMotion(b.build())


def grasps(bin_index, n_points, n_grasps=3, tier=None):
    X = np.tile(np.eye(4), (n_grasps, 1, 1))
    X[:, 0, 3] = np.arange(n_grasps) * 0.1  # far apart: no near-duplicates
    xyz = np.zeros((n_points, 3))
    tier = np.zeros(n_grasps, int) if tier is None else np.asarray(tier, int)
    terms = tuple({"antipodal": 0.0, "width": 0.05, "demoted": float(t)} for t in tier)
    return GraspSelection(bin_index, "ok" if n_grasps else "no_grasp", X,
                          np.linspace(-10, -5, n_grasps), terms, n_points, xyz, xyz.copy(),
                          0.01)


def make_planner(planner_type, arm, scenario=None, selections=(None, None), width_open=True,
                 q=HOME, settle_time=0.0):
    scenario = scenario or load_scenario("station")
    scenario = replace_path(scenario, "station.planner.settle_time", settle_time).validate()
    planner = planner_type(scenario, arm, station_bins(scenario.scene.bin), source=0)
    sim = Simulator(planner)
    context = sim.get_mutable_context()
    planner.GetInputPort("iiwa_state").FixValue(context, np.r_[q, np.zeros(7)])
    opening = 0.03 if width_open else 0.0  # holding a 6 cm object, or closed on nothing
    planner.GetInputPort("wsg_state").FixValue(context, [-opening, opening, 0.0, 0.0])
    for b in (0, 1):
        planner.GetInputPort(f"grasps_{b}").FixValue(context, selections[b] or grasps(b, 0, 0))
        planner.GetInputPort(f"surface_{b}").FixValue(context, BinSurface.empty(b))
    sim.Initialize()
    return planner, sim, context
