r"""Do PIs add anything to the raw window? The MLP, the PI LightCNN and the two side by side in one model.

On one robot's data the raw-window MLP beats every PI model (docs/results.md). This asks whether the images
carry anything the raw window lacks: a *hybrid* (:mod:`pi_gym.contact.hybrid`) reads both, the LightCNN's
fused feature maps and the MLP's last hidden layer concatenated into one classifier, all trained together
from scratch. The three train as Table II's stable-ground cells do (the ``table2`` protocol of
:mod:`pi_gym.contact.protocol`: the paper's recipe, the split by episode, the same windows, so the MLP and
the LightCNN are those cells trained again) and are scored at every step of the fused test episodes. Each
finished run goes into ``--json`` at once (and is committed with ``--commit``); a stopped run resumes from
it, and a finished one only prints the table: per gait and model the mean over seeds [95 % bootstrap
interval] and every seed, then the hybrid's gain over each single-input model, paired by seed.

    python benchmarks/pi_window.py --data data/b2-mpc2 --seeds 0,1,2 --json benchmarks/results/pi_window.json

``data/b2-mpc2`` is Table II's dataset: its ``pi-gym collect`` command is in docs/results.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pi_gym.contact.fit import fit
from pi_gym.contact.hybrid import MODELS, Pair, build
from pi_gym.contact.metrics import contact_metrics
from pi_gym.contact.models import predict_logits
from pi_gym.contact.protocol import GRID, PROTOCOLS, Cell, Protocol
from pi_gym.contact.windows import TrainingData, Windows
from pi_gym.provenance import provenance
from pi_gym.records import add_run, git_commit, interval_text, mean_ci, open_runs, paired, paired_points

Inputs = tuple[Pair, torch.Tensor]


def _pair(tiles: Windows, windows: Windows) -> Inputs:
    """The PI tiles and raw windows of the same windows, and their states (which must agree)."""
    if not np.array_equal(tiles[1], windows[1]):
        raise RuntimeError("the PI tiles and the raw windows were read at different steps")
    return Pair(torch.from_numpy(tiles[0]), torch.from_numpy(windows[0])), torch.from_numpy(tiles[1])


def gait_inputs(protocol: Protocol, data: str, gait: str) -> tuple[Inputs, Inputs, list[Inputs]]:
    """Training and validation windows of a gait's stable-ground cells, and its fused test windows by group.

    Read as :func:`~pi_gym.contact.fit.train_contact` reads a ``table2`` cell's: once for the LightCNN's
    tiles and once for the MLP's windows, at the same steps.
    """
    configs = (protocol.train_config(Cell(gait, "stable", m, 0), data) for m in ("light_cnn", "mlp"))
    pis, raw = (TrainingData.load(c) for c in configs)
    train, val = (_pair(pis.labelled(part), raw.labelled(part)) for part in ("train", "val"))
    groups = zip(pis.grouped(pis.parts("test"), "test"), raw.grouped(raw.parts("test"), "test"), strict=True)
    return train, val, [_pair(tiles, windows) for tiles, windows in groups]


def run(protocol: Protocol, data: str, gait: str, name: str, seed: int, inputs: tuple) -> dict[str, Any]:
    """Train one model as the cell ``gait-stable-<name>-<seed>`` is trained; score it on the fused test."""
    (train, val, test), config = inputs, protocol.train_config(Cell(gait, "stable", "mlp", seed), data)
    torch.manual_seed(seed)
    model, reads = build(name, train[0])

    def pick(x: Pair) -> Pair | torch.Tensor:
        return {"tiles": x.tiles, "windows": x.windows, "both": x}[reads]

    start = time.perf_counter()
    fit(model, (pick(train[0]), train[1]), (pick(val[0]), val[1]), config, progress=False)
    minutes = (time.perf_counter() - start) / 60
    predicted = np.concatenate([predict_logits(model, pick(x)).argmax(1).numpy() for x, _ in test])
    metrics = contact_metrics(predicted, torch.cat([states for _, states in test]).numpy())
    return {
        "gait": gait, "model": name, "seed": seed, "state_accuracy": metrics["state_accuracy"],
        "leg_avg_accuracy": metrics["leg_avg_accuracy"], "test_windows": metrics["samples"],
        "train_windows": len(train[1]), "train_minutes": round(minutes, 2), "provenance": provenance(),
    }  # fmt: skip


def print_table(runs: list[dict[str, Any]], gaits: list[str], models: list[str]) -> None:
    """Each model's state accuracy over seeds, then the hybrid's paired gain over each other model."""
    print("\n| gait | model | state acc. % | per seed | leg avg. acc. % | train time |")
    print("|---|---|---:|---|---:|---:|")
    found = {(r["gait"], r["model"], r["seed"]): r for r in runs}
    for gait in gaits:
        for name in models:
            rows = [r for k, r in sorted(found.items()) if k[:2] == (gait, name)]
            if not rows:
                continue
            cell = interval_text(*mean_ci([100 * r["state_accuracy"] for r in rows]), len(rows))
            seeds = " / ".join(f"{100 * r['state_accuracy']:.2f}" for r in rows)
            leg = np.mean([100 * r["leg_avg_accuracy"] for r in rows])
            minutes = np.mean([r["train_minutes"] for r in rows])
            print(f"| {gait} | {name} | {cell} | {seeds} | {leg:.2f} | "
                  f"{minutes:.1f} min |")  # fmt: skip

    def accuracy(gait: str, name: str) -> dict[int, float]:
        return {s: 100 * r["state_accuracy"] for (g, m, s), r in found.items() if (g, m) == (gait, name)}

    for gait in gaits:
        for other in (m for m in models if m != "hybrid"):
            if diff := paired(accuracy(gait, "hybrid"), accuracy(gait, other)):
                print(f"- {gait}: hybrid - {other} {paired_points(diff)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/b2-mpc2")
    parser.add_argument("--gaits", default="trot,crawl")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--json", type=Path, required=True, help="the runs' records: written, resumed from")
    parser.add_argument("--commit", action="store_true", help="commit --json after each finished run")
    protocol = PROTOCOLS["table2"]
    for knob in ("epochs", "first", "stride"):  # the recipe is table2's; smaller only to try the script
        parser.add_argument(f"--{knob}", type=int, default=getattr(protocol, knob), help="default: table2's")
    args = parser.parse_args()
    gaits, models = args.gaits.split(","), args.models.split(",")
    if unknown := sorted(set(models) - set(MODELS)):
        parser.error(f"unknown model {', '.join(unknown)}; expected some of {', '.join(MODELS)}")
    protocol = dataclasses.replace(protocol, epochs=args.epochs, first=args.first, stride=args.stride)
    settings = {"data": args.data, **{k: v for k, v in dataclasses.asdict(protocol).items() if k not in GRID}}
    try:
        record = open_runs(args.json, settings)
    except ValueError as error:
        parser.error(str(error))
    torch.set_num_threads(1)
    done = {(r["gait"], r["model"], r["seed"]) for r in record["runs"]}
    for gait in gaits:
        wanted = [(m, int(s)) for s in args.seeds.split(",") for m in models if (gait, m, int(s)) not in done]
        if not wanted:
            continue
        inputs = gait_inputs(protocol, args.data, gait)
        print(f"{gait}: {len(inputs[0][1])} training, {len(inputs[1][1])} validation, "
              f"{sum(len(s) for _, s in inputs[2])} test windows", flush=True)  # fmt: skip
        for name, seed in wanted:
            found = run(protocol, args.data, gait, name, seed, inputs)
            add_run(args.json, record, found)
            accuracy, minutes = 100 * found["state_accuracy"], found["train_minutes"]
            print(f"  {name} seed {seed}: {accuracy:.2f} % ({minutes:.1f} min)", flush=True)
            if args.commit:
                git_commit(args.json, f"results: pi_window {gait}-{name}-{seed}")
    print_table(record["runs"], gaits, models)


if __name__ == "__main__":
    main()
