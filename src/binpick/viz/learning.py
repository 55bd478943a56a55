"""The training figure of a grasp-success model: learning curves and calibration."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_training_figure(card, path: str | Path) -> Path:
    """Log-loss per tree on the training and validation piles, and the validation
    calibration (predicted against observed success), as a PNG at ``path``."""
    fig, (ax_loss, ax_cal) = plt.subplots(1, 2, figsize=(10, 4))
    for name, curves in card.curves.items():
        loss = curves.get("binary_logloss", [])
        ax_loss.plot(range(1, len(loss) + 1), loss, label=f"{name} piles")
    ax_loss.axvline(card.trees, color="grey", linestyle=":", label=f"kept: {card.trees} trees")
    ax_loss.set_xlabel("trees")
    ax_loss.set_ylabel("log-loss")
    ax_loss.set_title("learning curves")
    ax_loss.legend()
    cal = card.validation["calibration"]
    used = [i for i, n in enumerate(cal["count"]) if n]
    ax_cal.plot([0, 1], [0, 1], color="grey", linestyle=":", label="perfect")
    ax_cal.plot([cal["predicted"][i] for i in used], [cal["observed"][i] for i in used],
                marker="o", label=f"validation (ECE {cal['ece']:.3f})")
    for i in used:
        ax_cal.annotate(str(cal["count"][i]), (cal["predicted"][i], cal["observed"][i]),
                        fontsize=7, xytext=(3, -9), textcoords="offset points")
    ax_cal.set_xlim(0, 1)
    ax_cal.set_ylim(0, 1.02)
    ax_cal.set_xlabel("predicted P(success)")
    ax_cal.set_ylabel("observed success rate")
    ax_cal.set_title("calibration (points: grasps per bin)")
    ax_cal.legend(loc="upper left")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
