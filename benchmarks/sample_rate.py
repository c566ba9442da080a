r"""Contact estimation at two sample rates on the same walking: what a faster rate buys, over seeds.

A dataset collected at a fast rate (``pi-gym collect ... --control-dt 0.01``) is decimated ``--every`` times
slower (:func:`pi_gym.datasets.decimate`: the same episodes, sampled as a slower collection would), and each
model is trained at three settings: the slow rate with a window of ``--window`` steps, the fast rate with as
many steps (half the time span for ``--every 2``) and the fast rate with the same span (``every x window``
steps). Every setting trains and validates on the same instants of the same episodes (the slow rate's
windows from step ``--first``, every ``--stride`` steps; the fast rate's end at the same times) and is tested
at every slow-rate step of the test episodes from ``--first`` on (the fast rate's windows at the same
instants), so only the rate and the window differ. The recipe is a short one (``--epochs``, ``--lr``) over
strided training windows, the same for every setting. For each run the table also says where the wrong feet
are: the share within one and two slow-rate sample periods of that foot's nearest contact change (a
touchdown or a lift-off), and the state accuracy when a foot whose contact changes within one slow period of
the instant counts as right either way (timing within one sample). Each finished run goes into ``--json``
at once (and is committed with ``--commit``); a stopped run resumes from it, and a record made with other
settings is refused. The table gives per model and setting the mean over seeds [95 % bootstrap interval],
then each fast setting's difference from the slow rate, paired by seed.

    pi-gym collect --robot b2 --terrain flat,uneven,stairs --gait trot --friction 1.0 --control-dt 0.01 \
        --samples 360000 --workers 1 --out data/b2-mpc-100hz
    python benchmarks/sample_rate.py --data data/b2-mpc-100hz --scratch runs/sample-rate --seeds 0,1,2 \
        --json benchmarks/results/sample_rate.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pi_gym.contact.evaluate import predict_split
from pi_gym.contact.fit import trained_or_reused
from pi_gym.contact.metrics import contact_metrics, steps_to_change
from pi_gym.contact.recipe import TrainConfig
from pi_gym.datasets import RolloutDataset, decimate, state_contacts
from pi_gym.datasets.format import read_episode
from pi_gym.provenance import provenance
from pi_gym.records import (
    add_run,
    folder_written_whole,
    git_commit,
    interval_text,
    mean_ci,
    open_runs,
    paired,
    paired_points,
)

SETTINGS = ("slow", "fast", "fast, same span")
"""The three settings of a model: the slow rate, the fast rate with as many steps, with the same span."""


def transition_distance(dataset: RolloutDataset, first: int, stride: int) -> np.ndarray:
    """Per window end and foot ``(N, 4)``: seconds to that foot's nearest contact change (inf: none)."""
    out = []
    for episode in dataset.episodes:
        ends = dataset.window_ends(episode.steps, first, stride)
        contact = read_episode(episode, ("contact",))["contact"]
        out.append(steps_to_change(contact)[ends] * episode.attrs["dt"])
    return np.concatenate(out)


def run(args: argparse.Namespace, slow: Path, setting: str, kind: str, seed: int) -> dict[str, Any]:
    """Train (or reuse from ``--scratch``) one model at one setting and score it at every slow-rate step."""
    data, every, window = {
        "slow": (slow, 1, args.window),
        "fast": (Path(args.data), args.every, args.window),
        "fast, same span": (Path(args.data), args.every, args.every * args.window),
    }[setting]
    first = every * args.first + every - 1
    out = Path(args.scratch) / f"{data.name}-w{window}-{kind}-{seed}"
    config = TrainConfig(
        data=(str(data),), model=kind, window=window, first=first, stride=every * args.stride,
        eval_stride=every, epochs=args.epochs, lr=args.lr, seed=seed, name=out.name,
    )  # fmt: skip
    try:
        training = trained_or_reused(config, out).training
    except ValueError as err:  # --scratch holds a model of other settings
        raise SystemExit(str(err)) from None
    predicted, states, test = predict_split(out, str(data), log=lambda _: None)
    wrong = state_contacts(predicted) != state_contacts(states)
    distance = transition_distance(test, first, every)
    period = every * test.meta.dt  # the slow rate's sample period
    metrics = contact_metrics(predicted, states)
    return {
        "model": kind, "setting": setting, "seed": seed, "rate_hz": round(1 / test.meta.dt),
        "window": window, "span_ms": round(1000 * window * test.meta.dt),
        "state_accuracy": metrics["state_accuracy"], "leg_avg_accuracy": metrics["leg_avg_accuracy"],
        "foot_f1_mean": metrics["foot_f1_mean"], "test_windows": len(states),
        "near": [float(np.mean(distance[wrong] <= k * period)) for k in (1, 2)],
        "feet_near": float(np.mean(distance <= period)),
        # a foot whose contact changes within one slow period of the instant is right either way
        "tolerant_state_accuracy": float(np.mean(np.all(~wrong | (distance <= period), axis=1))),
        "train_windows": training.train_windows, "train_minutes": round(training.seconds / 60, 2),
        "provenance": provenance(),
    }  # fmt: skip


def print_table(runs: list[dict[str, Any]], models: list[str]) -> None:
    """Each model and setting over seeds, then each fast setting minus the slow rate, paired by seed."""
    print(
        "\n| model | rate | window | span | state acc. % | per seed | state acc., ±1 period % | leg avg. % | "
        "wrong feet within 1 / 2 slow periods of a change | train time |"
    )
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|---:|")
    found = {(r["model"], r["setting"], r["seed"]): r for r in runs}
    for kind in models:
        for setting in SETTINGS:
            rows = [r for k, r in sorted(found.items()) if k[:2] == (kind, setting)]
            if not rows:
                continue
            cell = interval_text(*mean_ci([100 * r["state_accuracy"] for r in rows]), len(rows))
            seeds = " / ".join(f"{100 * r['state_accuracy']:.2f}" for r in rows)
            tolerant, leg = (np.mean([100 * r[k] for r in rows]) for k in ("tolerant_state_accuracy",
                                                                          "leg_avg_accuracy"))  # fmt: skip
            near = np.mean([r["near"] for r in rows], axis=0) * 100
            minutes = np.mean([r["train_minutes"] for r in rows])
            print(f"| {kind} | {rows[0]['rate_hz']} Hz | {rows[0]['window']} | {rows[0]['span_ms']} ms | "
                  f"{cell} | {seeds} | {tolerant:.2f} | {leg:.2f} | "
                  f"{near[0]:.1f} / {near[1]:.1f} % | {minutes:.1f} min |")  # fmt: skip

    def accuracy(kind: str, setting: str) -> dict[int, float]:
        return {s: 100 * r["state_accuracy"] for (m, t, s), r in found.items() if (m, t) == (kind, setting)}

    for kind in models:
        for setting in SETTINGS[1:]:
            if diff := paired(accuracy(kind, setting), accuracy(kind, "slow")):
                print(f"- {kind}: {setting} - slow {paired_points(diff)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="a dataset collected at the fast rate")
    parser.add_argument("--scratch", default="runs/sample-rate", help="the decimated data and the models")
    parser.add_argument("--json", type=Path, required=True, help="the runs' records: written, resumed from")
    parser.add_argument("--commit", action="store_true", help="commit --json after each finished run")
    parser.add_argument("--every", type=int, default=2, help="the slow rate: one fast sample in every")
    parser.add_argument("--models", default="mlp,light_cnn")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--window", type=int, default=10, help="window at the slow rate, steps")
    parser.add_argument("--first", type=int, default=149, help="first window end, slow-rate steps")
    parser.add_argument("--stride", type=int, default=5, help="training windows' stride, slow steps")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--lr", type=float, default=1e-3)
    args = parser.parse_args()
    models, seeds = args.models.split(","), [int(s) for s in args.seeds.split(",")]
    settings = {k: getattr(args, k) for k in ("data", "every", "window", "first", "stride", "epochs", "lr")}
    try:
        record = open_runs(args.json, settings)
    except ValueError as error:
        parser.error(str(error))
    torch.set_num_threads(1)
    slow = Path(args.scratch) / f"{Path(args.data).name}-every{args.every}"
    if not slow.is_dir():
        start = time.perf_counter()
        with folder_written_whole(slow) as partial:
            decimate(args.data, partial, args.every)
        print(f"{slow}: decimated in {time.perf_counter() - start:.0f} s", flush=True)
    done = {(r["model"], r["setting"], r["seed"]) for r in record["runs"]}
    for seed in seeds:
        for kind in models:
            for setting in (s for s in SETTINGS if (kind, s, seed) not in done):
                found = run(args, slow, setting, kind, seed)
                add_run(args.json, record, found)
                print(f"  {kind} {setting} seed {seed}: {100 * found['state_accuracy']:.2f} % "
                      f"({found['train_minutes']:.1f} min)", flush=True)  # fmt: skip
                if args.commit:
                    git_commit(args.json, f"results: sample_rate {kind} {setting} seed {seed}")
    print_table(record["runs"], models)


if __name__ == "__main__":
    main()
