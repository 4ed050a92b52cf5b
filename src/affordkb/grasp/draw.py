"""A picture of the top grasps drawn on the object (and its neighbours), seen from two sides."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.plan import GraspPlan


def hand_lines(pose: np.ndarray, width: float, finger: float = 0.045, palm: float = 0.03) -> list[np.ndarray]:
    """Segments of a schematic parallel-jaw hand: two fingers, the bar between them and the wrist."""
    x, z, p = pose[:3, 0], pose[:3, 2], pose[:3, 3]
    half = (width / 2 + 0.005) * x
    tips = [p + half, p - half]
    bases = [t - finger * z for t in tips]
    wrist = (bases[0] + bases[1]) / 2
    return [np.array([tips[0], bases[0]]), np.array([tips[1], bases[1]]), np.array([bases[0], bases[1]]),
            np.array([wrist, wrist - palm * z])]


def draw_grasps(plan: GraspPlan, target: ObjectGeometry, path: str | Path, top: int = 5) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 5))
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.85, max(1, top)))
    for k, (elev, azim) in enumerate(((20, -60), (75, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for part, mesh in target.parts.items():
            v = np.asarray(mesh.sample(600)) if mesh.area > 0 else np.asarray(mesh.vertices)
            ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=2, alpha=0.35, label=part)
        ax.scatter(*target.com, color="red", s=40, marker="*", label="centre of mass")
        for i, c in enumerate(plan.ranked[:top]):
            for seg in hand_lines(c.pose, c.width):
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colours[i], lw=2.5 if i == 0 else 1.2)
        lo, hi = target.bounds
        centre, r = (lo + hi) / 2, float(np.max(hi - lo)) / 2 + 0.06
        ax.set_xlim(centre[0] - r, centre[0] + r)
        ax.set_ylim(centre[1] - r, centre[1] + r)
        ax.set_zlim(centre[2] - r, centre[2] + r)
        ax.view_init(elev=elev, azim=azim)
        if elev > 60:
            ax.set_zticks([])
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    best = plan.best
    fig.suptitle(f"{plan.method}: {plan.task} with {plan.object}; best of {len(plan.ranked)} acceptable: "
                 + (f"the {best.part} (s_geom {best.s_geom:.2f}, s_stable {best.s_stable or 0:.2f}, "
                    f"{(best.com_distance or 0) * 100:.1f} cm from the CoM)" if best else "none"), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
