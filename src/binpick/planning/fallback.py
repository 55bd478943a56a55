"""Which grasps a planner may try when none passes the post-checks.

Both rigs follow one order (the clutter rounds of the floating gripper and the
station's state machine): grasps that pass every post-check first; when none
is left, a push; when no push is left, grasps demoted for their pose only
(tier 1: tilted about a level closing axis, or tight; most still hold) while the
failures in a row stay under the limit, then one with its closing axis pitched
too or that failed a check of the cloud around it (tier 2: most slip or take
two) only right after a success or a push.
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
