"""Which grasps a planner may try when none passes the post-checks.

Both rigs follow one order (the clutter rounds of the floating gripper and the
station's state machine): grasps that pass every post-check first; when none
is left, a push; when no push is left, grasps demoted for their pose only
(tier 1: tilted about a level closing axis, or tight; most still hold) while the
failures in a row stay under the limit, then one with its closing axis pitched
too or that failed a check of the cloud around it (tier 2: most slip or take
two) only right after a success or a push.

An arm adds one step: when the grasps that pass every check are all out of its
reach (no IK or no path for any of them), it plans the tier-1 grasps next, in the
same decision, before that counts as a no_path attempt (``reach_fallback``).
"""

from __future__ import annotations


def fallback_tiers(failures: int, max_failures: int) -> tuple[int, ...]:
    """The demotion tiers worth a try, in order, once no push is left, after
    ``failures`` failed grasps in a row (limit ``max_failures``)."""
    tiers = []
    if failures < max_failures:
        tiers.append(1)
    if failures == 0:
        tiers.append(2)
    return tuple(tiers)


# The tier planned next when every grasp of a tier is out of the arm's reach. In the
# station's no_path decisions the passing grasps were the pile's far, tilted ones whose
# wrist the iiwa cannot reach, while the tier-1 grasps, mostly level and tight ones,
# could all be planned: planning them spares a failed attempt and a push.
_REACH_FALLBACK = {0: 1}


def reach_fallback(tier: int) -> int | None:
    """The demotion tier whose grasps an arm plans next when it can reach none of
    ``tier``'s (None: none; a no_path attempt then)."""
    return _REACH_FALLBACK.get(tier)
