"""Cross-robot generalisation of the PI contact head: train on four robots, test on the fifth.

Every robot's dataset lives in ``--data/<robot>`` (written by ``pi-gym collect``). The held-out robot is
tested on all its episodes, its PIs encoded with percentile bounds of its own signals (a calibration that
needs no labels, as a user would run on a new robot). The same model trained on the other four is also
tested on their own test splits, for reference. Finished runs in ``--out`` are skipped.

    python benchmarks/cross_robot.py --data data/cross --out runs/cross --held-out go1
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from pi_gym.contact.train import TrainConfig, evaluate_model, train_contact

ROBOTS = ("b2", "go1", "go2", "aliengo", "mini_cheetah")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cross")
    parser.add_argument("--out", default="runs/cross")
    parser.add_argument("--held-out", default=",".join(ROBOTS), help="comma-separated robots to hold out")
    parser.add_argument("--stride", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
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
        held = evaluate_model(out, Path(args.data) / held_out, "all")
        rows.append({"held_out": held_out, "train": train_robots, "held_out_metrics": held,
                     "seen_test_metrics": card["metrics"]["test"], "seconds": card["training"]["seconds"],
                     "train_windows": card["training"]["train_windows"]})  # fmt: skip
    (Path(args.out) / f"results-{args.held_out.replace(',', '-')}.json").write_text(
        json.dumps(rows, indent=1)
    )
    print("| held-out robot | trained on | state acc. | leg avg acc. | foot F1 | seen robots: state acc. | "
          "foot F1 | train time |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        h, s = r["held_out_metrics"], r["seen_test_metrics"]
        print(
            f"| {r['held_out']} | {', '.join(r['train'])} | {100 * h['state_accuracy']:.2f} | "
            f"{100 * h['leg_avg_accuracy']:.2f} | {h['foot_f1_mean']:.4f} | "
            f"{100 * s['state_accuracy']:.2f} | {s['foot_f1_mean']:.4f} | {r['seconds'] / 60:.1f} min |"
        )


if __name__ == "__main__":
    main()
