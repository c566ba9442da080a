"""Cross-robot generalisation of the PI contact head: train on four robots, test on the fifth.

Every robot's dataset lives in ``--data/<robot>`` (written by ``pi-gym collect``). The held-out robot is
tested on all its episodes, its PIs encoded with each of ``--held-out-bounds``: ``own``, percentile bounds of
its own signals (a calibration that needs no labels, as a user would run on a new robot), and ``froude``, the
training robots' bounds carried to its size by dynamic similarity (:func:`pi_gym.bounds.froude_scaled` by
leg length and mass, averaged over the four; no data of the new robot needed). The same model is also tested
on the test splits of the four it was trained on, for reference. Finished runs in ``--out`` are skipped.
``--describe`` prints each robot's size, gait frequency and signal spreads first.

    python benchmarks/cross_robot.py --data data/cross --out runs/cross --held-out go1
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np
import torch

from pi_gym.bounds import Bounds, froude_scaled, leg_lengths
from pi_gym.contact.train import TrainConfig, evaluate_model, load_dataset, train_contact
from pi_gym.datasets import RolloutDataset
from pi_gym.envs.robots import get_robot

ROBOTS = ("b2", "go1", "go2", "aliengo", "mini_cheetah")
HELD_OUT_BOUNDS = ("own", "froude")


def robot_size(dataset: RolloutDataset) -> tuple[float, float]:
    """Mean leg length (m) and total mass (kg) of a dataset's robot, from its MuJoCo model."""
    model = mujoco.MjModel.from_xml_path(str(get_robot(dataset.robot).xml))
    return float(np.mean(list(leg_lengths(model, dataset.layout).values()))), float(model.body_subtreemass[0])


def froude_bounds(card: dict, dataset: RolloutDataset, sizes: dict[str, tuple[float, float]]) -> Bounds:
    """The mean of the card's robots' bounds, each carried to the size of ``dataset``'s robot."""
    length, mass = sizes[dataset.robot]
    scaled = [
        froude_scaled(Bounds.from_dict(card["bounds"][r]), length / sizes[r][0], mass / sizes[r][1])
        for r in card["robots"]
    ]
    values = {
        s: tuple(np.mean([b.values[s][k] for b in scaled], axis=0) for k in (0, 1)) for s in scaled[0].values
    }
    return Bounds(values, dict.fromkeys(values, "froude"), {"robot": dataset.robot, "from": card["robots"]})


def describe(dataset: RolloutDataset, size: tuple[float, float]) -> str:
    """A table row: size, touchdowns per second and duty factor by gait, 1st-99th percentile spreads."""
    names, span = list(dataset.file_layout.feature_names), dataset.window * dataset.meta.dt
    cells = [dataset.robot, f"{size[0]:.3f}", f"{size[1]:.1f}"]
    for gait in ("trot", "crawl"):
        part = dataset.filter(gait=gait)
        contacts = [part.episode(i)[1] for i in range(len(part.episodes))]
        hz = np.mean([np.sum(np.diff(c.astype(int), axis=0) == 1) / (len(c) * dataset.meta.dt * c.shape[1])
                      for c in contacts])  # fmt: skip
        cells += [f"{hz:.2f} Hz ({span * hz:.2f})", f"{np.mean([c.mean() for c in contacts]):.2f}"]
    x = dataset.samples(stride=10)[0]
    for n in ("joint_pos/LF/HFE", "joint_pos/LF/KFE", "joint_vel/LF/KFE", "foot_vel/LF/x", "base_ang_vel/x"):
        lo, mid, hi = np.percentile(x[:, names.index(n)], (1, 50, 99))
        cells.append(f"{lo:.2f} / {mid:.2f} / {hi:.2f}")
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cross")
    parser.add_argument("--out", default="runs/cross")
    parser.add_argument("--held-out", default=",".join(ROBOTS), help="comma-separated robots to hold out")
    parser.add_argument("--held-out-bounds", default=",".join(HELD_OUT_BOUNDS), help="own and/or froude")
    parser.add_argument("--stride", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--describe", action="store_true", help="print each robot's gait and signals first")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    kinds = args.held_out_bounds.split(",")
    if set(kinds) - set(HELD_OUT_BOUNDS):
        parser.error(f"--held-out-bounds takes some of {HELD_OUT_BOUNDS}, got {args.held_out_bounds}")
    datasets = {r: load_dataset(Path(args.data) / r, 10, None) for r in ROBOTS}
    sizes = {r: robot_size(d) for r, d in datasets.items()}
    if args.describe:
        print("| robot | leg length (m) | mass (kg) | trot: touchdowns/s (cycles per window) | duty | crawl: "
              "touchdowns/s | duty | LF HFE (rad): p1 / p50 / p99 | LF KFE (rad) | LF KFE (rad/s) | "
              "LF foot x (m/s) | base roll rate (rad/s) |")  # fmt: skip
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r, d in datasets.items():
            print(describe(d, sizes[r]))
    rows = []
    for held_out in args.held_out.split(","):
        train_robots = [r for r in ROBOTS if r != held_out]
        out = Path(args.out) / f"without-{held_out}"
        if not (out / "card.json").is_file():
            config = TrainConfig(
                data=tuple(str(Path(args.data) / r) for r in train_robots), stride=args.stride,
                epochs=args.epochs, lr=args.lr, name=out.name,
            )  # fmt: skip
            train_contact(config, out, progress=False)
        card = json.loads((out / "card.json").read_text())
        bounds = {"own": None, "froude": froude_bounds(card, datasets[held_out], sizes)}
        held = {k: evaluate_model(out, Path(args.data) / held_out, "all", bounds=bounds[k]) for k in kinds}
        rows.append({"held_out": held_out, "train": train_robots, "held_out_metrics": held,
                     "seen_test_metrics": card["metrics"]["test"], "seconds": card["training"]["seconds"],
                     "train_windows": card["training"]["train_windows"]})  # fmt: skip
    (Path(args.out) / f"results-{args.held_out.replace(',', '-')}.json").write_text(
        json.dumps(rows, indent=1)
    )
    print("| held-out robot | trained on | held-out bounds | state acc. | leg avg acc. | foot F1 | "
          "seen robots: state acc. | foot F1 | train time |")  # fmt: skip
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        s = r["seen_test_metrics"]
        for kind, h in r["held_out_metrics"].items():
            print(
                f"| {r['held_out']} | {', '.join(r['train'])} | {kind} | {100 * h['state_accuracy']:.2f} | "
                f"{100 * h['leg_avg_accuracy']:.2f} | {h['foot_f1_mean']:.4f} | "
                f"{100 * s['state_accuracy']:.2f} | {s['foot_f1_mean']:.4f} | {r['seconds'] / 60:.1f} min |"
            )


if __name__ == "__main__":
    main()
