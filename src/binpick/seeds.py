"""The registry of named random streams.

Every random draw uses a ``numpy.random.Generator`` made from the scenario's
seed and one of these streams (plus, where a run repeats a draw, the index
of the repeat), so draws of different kinds never share a sequence. The
numbers are part of the results: changing one changes every figure that
uses it.
"""

from __future__ import annotations

import enum

import numpy as np


class Stream(enum.IntEnum):
    """Stream ids of the scenario seed, one per kind of draw."""

    OBJECTS = 0  # which objects a scene holds (and their random sizes)
    DROP_POSES = 1  # where and how each object starts its fall
    REDROP = 2  # where objects that ended outside the bin are dropped again
    CLUTTER_GRASP = 7  # a clutter round's grasp sampling, per attempt
    CLUTTER_PUSH = 8  # a clutter round's push side, when the cloud is centred
    PERCEPTION_NOISE = 10  # depth noise and dropout
    SYNTHETIC_CLOUD = 20  # `binpick grasp --cloud synthetic`: the sampled cloud
    GRASP_SAMPLING = 21  # `binpick grasp`: the samplers' draws
    # The equilibrium demos' random start configuration. It shares 7 with
    # CLUTTER_GRASP (an alias), kept so that published figures repeat: the two
    # never meet in one run (a sphere pile has no grasps).
    EQUILIBRIUM_START = 7
    STATION_NOISE = 40  # the station's depth noise, per bin and attempt
    STATION_GRASP = 41  # the station's grasp sampling, per bin and attempt
    STATION_PLAN = 42  # the station's IK restarts and push choices, per attempt
    TURNOVER_OBJECTS = 43  # the all-day run's reserve of objects to add
    TURNOVER = 44  # which objects it retires, and where added ones are dropped
    TUNE_SEARCH = 50  # `binpick tune --method random`: the sampled parameter sets
    LABEL_PICK = 60  # `binpick data`: which lower-ranked candidates a stage labels


def generator(seed: int, stream: Stream, *more: int) -> np.random.Generator:
    """The Generator of ``stream`` of ``seed`` (``more``: e.g. a round or attempt index)."""
    return np.random.default_rng([int(seed), int(stream), *map(int, more)])
