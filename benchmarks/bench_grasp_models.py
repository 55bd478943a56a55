"""Which grasp-success model wins on the validation piles: trees on features, or PointNet.

Both learn from the same labelled grasps (``binpick data`` folders) with the same
split by pile seed (``experiments.training.split_by_pile``):
- the shipped kind: LightGBM trees on ``grasping.features`` (``binpick train``);
- a PointNet-style network (PyTorch, CPU) on each row's ``cloud_G``, the cloud
  in and around the gripper in its own frame: a shared per-point MLP, a max
  pool, a small classifier head, trained with the gripper's half-turn symmetry
  as augmentation.
Scored on the validation piles: ROC-AUC, Brier score and precision at top-1 of
each pile state (``training.top1``). The result decides which kind ships.

    python benchmarks/bench_grasp_models.py --data DIR [DIR ...] [--epochs 40] [--points 256]

PyTorch is not a binpick dependency: pip install torch==2.13.0 (the CPU wheel).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _provenance import code_version, short_version  # noqa: E402
from binpick.experiments import dataset
from binpick.experiments.training import read_labelled, roc_auc, split_by_pile, top1, train_model

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SCALE = 10.0  # cloud_G is within about 0.15 m of G: scaled to about unit size


def clouds(folders: list[Path], n_points: int, seed: int) -> np.ndarray:
    """(N, 6, n_points) float32: each row's cloud_G, resampled to n_points (in the row
    order of ``read_labelled``)."""
    rng = np.random.default_rng(seed)
    out = []
    for folder in folders:
        rounds = dataset.finished_rounds(folder)
        for part in dataset.attempt_parts(folder):
            if int(part.name[1:6]) not in rounds:
                continue
            for c in dataset.read_part(part).column("cloud_G").to_pylist():
                c = np.asarray(c, np.float32).reshape(-1, 6)
                if not len(c):
                    c = np.zeros((1, 6), np.float32)
                pick = rng.choice(len(c), n_points, replace=len(c) < n_points)
                pts = c[pick].copy()
                pts[:, :3] *= SCALE
                out.append(pts.T)
    return np.stack(out)


def train_pointnet(P_train, y_train, P_val, epochs: int, seed: int, threads: int):
    import torch
    from torch import nn

    torch.manual_seed(seed)
    torch.set_num_threads(threads)

    class PointNet(nn.Module):
        def __init__(self):
            super().__init__()
            self.points = nn.Sequential(nn.Conv1d(6, 64, 1), nn.ReLU(), nn.Conv1d(64, 128, 1),
                                        nn.ReLU(), nn.Conv1d(128, 256, 1), nn.ReLU())
            self.head = nn.Sequential(nn.Linear(256, 128), nn.ReLU(), nn.Dropout(0.2),
                                      nn.Linear(128, 1))

        def forward(self, x):
            return self.head(self.points(x).max(dim=2).values).squeeze(1)

    net = PointNet()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-5)
    loss_fn = nn.BCEWithLogitsLoss()
    X = torch.from_numpy(P_train)
    y = torch.from_numpy(y_train.astype(np.float32))
    gen = torch.Generator().manual_seed(seed)
    # The WSG 50 looks the same after a half turn about y_G: (x, z) -> (-x, -z).
    flip = torch.tensor([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0]).view(1, 6, 1)
    losses = []
    t0 = time.perf_counter()
    for _ in range(epochs):
        net.train()
        order = torch.randperm(len(X), generator=gen)
        total = 0.0
        for b in range(0, len(X), 64):
            idx = order[b:b + 64]
            xb = X[idx]
            mask = (torch.rand(len(idx), generator=gen) < 0.5).view(-1, 1, 1)
            xb = torch.where(mask, xb * flip, xb)
            opt.zero_grad()
            loss = loss_fn(net(xb), y[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(X))
    seconds = time.perf_counter() - t0
    net.eval()
    with torch.no_grad():
        p = torch.sigmoid(net(torch.from_numpy(P_val))).numpy()
    return p, losses, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", type=Path, required=True)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--points", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2, help="PyTorch's CPU threads")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    code = code_version()
    data = read_labelled(args.data)
    train, val = split_by_pile(data, 0.2, args.seed)
    va = data.take(val)
    with tempfile.TemporaryDirectory() as tmp:
        card = train_model(data, Path(tmp), seed=args.seed)
    P = clouds(args.data, args.points, args.seed)
    p_net, losses, seconds = train_pointnet(P[train], data.y[train], P[val], args.epochs,
                                            args.seed, args.threads)
    rows = [
        {"model": "LightGBM on features", "auc": card.validation["auc"],
         "brier": card.validation["brier"], "top1": card.validation["top1"]["model_within_tiers"],
         "train_s": card.train_seconds},
        {"model": f"PointNet on cloud_G ({args.points} points, {args.epochs} epochs)",
         "auc": roc_auc(va.y, p_net), "brier": float(np.mean((p_net - va.y) ** 2)),
         "top1": top1(va, p_net)["model_within_tiers"], "train_s": seconds},
    ]
    t1 = card.validation["top1"]
    meta = {"train": len(train), "validation": len(val), "states": t1["states"],
            "geometric_top1": t1["geometric"], "oracle_top1": t1["oracle"],
            "auc_geometric": card.validation["auc_geometric"], "code": code,
            "date": time.strftime("%Y-%m-%d"), "pointnet_losses": losses}
    lines = [f"Grasp-success models on the same split by pile seed: {meta['train']} training and "
             f"{meta['validation']} validation labels ({meta['states']} validation pile states), "
             f"commit {short_version(code)}, {meta['date']}. Top-1: "
             "success of the best-scored candidate of each pile state, within the check tiers "
             f"(the geometric cost: {100 * meta['geometric_top1']:.1f}%, the best possible: "
             f"{100 * meta['oracle_top1']:.1f}%; the geometric rank's ROC-AUC "
             f"{meta['auc_geometric']:.3f}).", "",
             "| model | ROC-AUC | Brier | top-1 | training s |", "|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['auc']:.3f} | {r['brier']:.3f} | "
                     f"{100 * r['top1']:.1f}% | {r['train_s']:.1f} |")
    text = "\n".join(lines) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "grasp_models.json").write_text(json.dumps({"meta": meta, "rows": rows},
                                                           indent=1))
    (args.out / "grasp_models.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
