"""Small pictures of single grasp attempts: the cloud near the gripper, in the gripper
frame, with the WSG 50's palm and fingers drawn where the grasp put them.

Drawn from the attempt row alone (``cloud_G``: the points and normals in G), so
a gallery needs no simulation. Points are coloured by how well their normal
lines up with the closing axis x_G (|n_x|: 1 is antipodal-friendly).
"""

from __future__ import annotations

import itertools

import numpy as np

from binpick.models.gripper import WSG_50
from binpick.report.figures import plt, png

# Points drawn per picture at most (evenly thinned beyond).
MAX_POINTS = 1500


def _plot_frame(p_G: np.ndarray) -> np.ndarray:
    """Plot axes (x, y, z) for points in G: x_G across, z_G into the page, the approach
    (+y_G) pointing down, as in a top-down grasp."""
    return np.stack([p_G[..., 0], p_G[..., 2], -p_G[..., 1]], axis=-1)


def _box_edges(centre: np.ndarray, half: np.ndarray) -> list[np.ndarray]:
    corners = np.array(list(itertools.product(*[(-1, 1)] * 3)), float) * half + centre
    edges = []
    for i, j in itertools.combinations(range(8), 2):
        if np.count_nonzero(corners[i] != corners[j]) == 1:
            edges.append(corners[[i, j]])
    return edges


def attempt_image(row: dict, separation: float, size_in: float = 2.6) -> bytes:
    """PNG of one attempt; ``separation``: m, the finger opening the grasp used."""
    cloud = np.asarray(row["cloud_G"], float).reshape(-1, 6)
    if len(cloud) > MAX_POINTS:
        cloud = cloud[np.linspace(0, len(cloud) - 1, MAX_POINTS).astype(int)]
    fig = plt.figure(figsize=(size_in, size_in))
    ax = fig.add_subplot(projection="3d")
    if len(cloud):
        p = _plot_frame(cloud[:, :3])
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=np.abs(cloud[:, 3]), cmap="viridis",
                   vmin=0.0, vmax=1.0, s=2, depthshade=False)
    centres, half = WSG_50.boxes_G(separation)
    for centre, h in zip(centres, half):
        for edge in _box_edges(centre, h):
            e = _plot_frame(edge)
            ax.plot(e[:, 0], e[:, 1], e[:, 2], color="#444444", lw=0.8)
    lo, hi = WSG_50.region_G(separation)
    for edge in _box_edges(0.5 * (lo + hi), 0.5 * (hi - lo)):
        e = _plot_frame(edge)
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color="#d9534f", lw=0.6, ls="--")
    reach = 0.1
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_zlim(-0.17, 0.03)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=18, azim=-70)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    return png(fig)


def gallery_rows(rows: list[dict], failures: int, successes: int,
                 rng: np.random.Generator) -> list[dict]:
    """The attempts to draw: up to ``failures`` failed grasps (in order) and a random
    sample of ``successes`` successful ones. Pushes and attempts without a grasp pose
    (no_path) are not drawn."""
    drawable = [r for r in rows if r["outcome"] != "push" and len(r["cloud_G"])
                and np.all(np.isfinite(r["X_WG"]))]
    failed = [r for r in drawable if r["outcome"] != "success"][:failures]
    ok = [r for r in drawable if r["outcome"] == "success"]
    if len(ok) > successes:
        keep = np.sort(rng.choice(len(ok), size=successes, replace=False))
        ok = [ok[i] for i in keep]
    return failed + ok
