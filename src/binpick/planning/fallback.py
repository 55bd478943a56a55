"""Which grasps a planner may try when none passes the post-checks.

Both rigs follow one order (the clutter rounds of the floating gripper and the
station's state machine): grasps that pass every post-check first; when none
is left, a push; when no push is left, grasps demoted for their pose only
(tier 1: tilted or tight, but passing every check of the cloud; most hold),
then those that failed a check of the cloud around it (tier 2: most slip or
take two), while the failures in a row stay under the limit.

Tier 2 was once tried only right after a success or a push, when it held only
the few grasps a cloud check demotes. Since the cloud checks also run on
tilted hands, it holds the tilted pinches across a box's edge too, which tier
1 used to hold and try until the limit; trying them once only ended a station
round after 18 s with nine objects in the bin (README, "Clearing with the
iiwa station").
"""

from __future__ import annotations


def fallback_tiers(failures: int, max_failures: int) -> tuple[int, ...]:
    """The demotion tiers worth a try, in order, once no push is left, after
    ``failures`` failed grasps in a row (limit ``max_failures``)."""
    return (1, 2) if failures < max_failures else ()
