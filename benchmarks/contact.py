"""The PI paper's Table II protocol on a rollout dataset: contact estimation on stable and slippery ground.

For each gait: train on stable ground (friction 1.0) and test on the stable, slippery (0.2) and fused test
episodes; train on fused (both) and test on fused. Every model is tested on the same labelled samples
(windows end at step ``--first`` of an episode or later, every ``--stride`` steps) of the same split by
episode. Training takes every ``--stride``-th window of the stable episodes and every ``--fused-stride``-th of
the fused ones (twice as many), so both training sets are about the same size. Finished runs are kept in
``--out`` and skipped when the script is run again; ``--train`` picks the training sets, so that the two
halves of a table can train side by side, one process each.

    python benchmarks/contact.py --data data/b2 --out runs/table2 --gaits trot
    python benchmarks/contact.py --data data/b2 --out runs/table2 --gaits trot --train fused
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from pi_gym.contact.baselines import GRFThreshold
from pi_gym.contact.card import ModelCard
from pi_gym.contact.evaluate import evaluate_model
from pi_gym.contact.fit import train_contact
from pi_gym.contact.inputs import model_inputs
from pi_gym.contact.metrics import contact_metrics
from pi_gym.contact.recipe import TrainConfig
from pi_gym.contact.windows import keep_frictions, load_splits

STABLE, SLIPPERY = 1.0, 0.2
TRAIN_SETS = {"stable": (STABLE,), "fused": None}
TEST_SETS = {"stable": ["stable", "slippery", "fused"], "fused": ["fused"]}
FRICTIONS = {"stable": (STABLE,), "slippery": (SLIPPERY,), "fused": None}
NAMES = {
    "concat_cnn": "PI ConcatCNN",
    "light_cnn": "PI LightCNN",
    "lin_cnn": "Lin et al. CNN",
    "mlp": "MLP (10 steps)",
    "grf": "GRF threshold",
}


def grf_rows(args: argparse.Namespace, gait: str) -> list[dict]:
    parts = load_splits(args.data, 10, ("foot_force",), (gait,), TrainConfig.split, 0)
    rows = []
    for train_set, frictions in args.train.items():
        start = time.perf_counter()
        train = keep_frictions(parts["train"], frictions)
        forces, states = model_inputs(GRFThreshold.input_kind, train, None, args.first, args.stride)
        model = GRFThreshold().fit(forces, states)
        seconds = time.perf_counter() - start
        for test_set in TEST_SETS[train_set]:
            test = keep_frictions(parts["test"], FRICTIONS[test_set])
            f, s = model_inputs(GRFThreshold.input_kind, test, None, args.first, args.stride)
            rows.append(
                {"gait": gait, "model": "grf", "train": train_set, "test": test_set, "seconds": seconds,
                 "threshold": model.threshold, **contact_metrics(model.predict(f), s)}
            )  # fmt: skip
    return rows


def learned_rows(args: argparse.Namespace, gait: str, kind: str) -> list[dict]:
    rows = []
    for train_set, frictions in args.train.items():
        out = Path(args.out) / f"{gait}-{train_set}-{kind}"
        if not (out / "card.json").is_file():
            stride = args.fused_stride if train_set == "fused" else args.stride
            config = TrainConfig(
                data=(args.data,), model=kind, gaits=(gait,), frictions=frictions, first=args.first,
                stride=stride, eval_stride=args.stride, epochs=args.epochs, lr=args.lr, seed=args.seed,
                name=out.name,
            )  # fmt: skip
            train_contact(config, out, progress=args.progress)
        run = ModelCard.from_json(out / "card.json").training
        for test_set in TEST_SETS[train_set]:
            metrics = evaluate_model(out, args.data, "test", FRICTIONS[test_set])
            rows.append(
                {"gait": gait, "model": kind, "train": train_set, "test": test_set, "seconds": run.seconds,
                 "train_windows": run.train_windows, "epochs": run.epochs_run, **metrics}
            )  # fmt: skip
    return rows


def print_table(rows: list[dict]) -> None:
    print(
        "| gait - test | model | train | state acc. | state F1 | LF | RF | LH | RH | leg avg | foot F1 | "
        "train time |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    order = {"stable": 0, "slippery": 1, "fused": 2}
    for r in sorted(
        rows, key=lambda r: (r["gait"], order[r["test"]], r["model"] != "concat_cnn", r["model"])
    ):
        legs = " | ".join(f"{100 * v:.2f}" for v in r["leg_accuracy"].values())
        print(
            f"| {r['gait']} - {r['test']} | {NAMES[r['model']]} | {r['train']} | "
            f"{100 * r['state_accuracy']:.2f} | {r['state_macro_f1']:.4f} | {legs} | "
            f"{100 * r['leg_avg_accuracy']:.2f} | {r['foot_f1_mean']:.4f} | {r['seconds'] / 60:.1f} min |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/b2")
    parser.add_argument("--out", default="runs/table2")
    parser.add_argument("--gaits", default="trot,crawl")
    parser.add_argument("--models", default="concat_cnn,lin_cnn,mlp,grf")
    parser.add_argument(
        "--train", default="stable,fused", help=f"training sets, comma-separated, of {', '.join(TRAIN_SETS)}"
    )
    parser.add_argument(
        "--first", type=int, default=149, help="Lin et al.'s window needs 150 steps of history"
    )
    parser.add_argument("--stride", type=int, default=10, help="steps between windows (test: always)")
    parser.add_argument(
        "--fused-stride", type=int, default=20, help="training stride on fused data (twice the episodes)"
    )
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads of this process")
    parser.add_argument("--progress", action="store_true")
    args = parser.parse_args()
    unknown = sorted(set(args.train.split(",")) - set(TRAIN_SETS))
    if unknown:
        parser.error(f"--train takes {', '.join(TRAIN_SETS)}, comma-separated; got {', '.join(unknown)}")
    args.train = {t: TRAIN_SETS[t] for t in args.train.split(",")}
    torch.set_num_threads(args.threads)
    rows = []
    for gait in args.gaits.split(","):
        for kind in args.models.split(","):
            rows += grf_rows(args, gait) if kind == "grf" else learned_rows(args, gait, kind)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    name = "-".join([args.gaits, args.models, *args.train]).replace(",", "-")
    (Path(args.out) / f"results-{name}.json").write_text(json.dumps(rows, indent=1))
    print_table(rows)


if __name__ == "__main__":
    main()
