r"""Contact estimation at two sample rates on the same walking: where the errors lie, what a faster rate buys.

A dataset collected at a fast rate (``pi-gym collect ... --control-dt 0.01``) is decimated ``--every`` times
slower (:func:`pi_gym.datasets.decimate`: the same episodes, sampled as a slower collection would), and each
model is trained three times: at the slow rate with a window of ``--window`` steps, at the fast rate with as
many steps (half the time span for ``--every 2``) and at the fast rate with the same span (``every x window``
steps). Every run trains, validates and is tested on the same instants of the same episodes (the slow rate's
windows from step ``--first``, every ``--stride`` steps; the fast rate's end at the same times), so only the
rate and the window differ. For each run the table also says where the wrong feet are: the share within one
and two slow-rate sample periods of that foot's nearest contact change (a touchdown or a lift-off), and the
state accuracy when a foot whose contact changes within one slow period of the instant counts as right either
way (timing within one sample). Finished runs are kept in ``--out`` and skipped when the script is run again.

    pi-gym collect --robot b2 --terrain flat,uneven,stairs --gait trot --friction 1.0 --control-dt 0.01 \
        --samples 360000 --workers 2 --out data/b2-mpc-100hz
    python benchmarks/sample_rate.py --data data/b2-mpc-100hz --out runs/sample-rate --every 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from pi_gym.contact.card import ModelCard
from pi_gym.contact.evaluate import predict_split
from pi_gym.contact.fit import train_contact
from pi_gym.contact.metrics import contact_metrics, steps_to_change
from pi_gym.contact.recipe import TrainConfig
from pi_gym.datasets import RolloutDataset, decimate, state_contacts
from pi_gym.datasets.format import read_episode


def transition_distance(dataset: RolloutDataset, first: int, stride: int) -> np.ndarray:
    """Per window end and foot ``(N, 4)``: seconds to that foot's nearest contact change (inf: none)."""
    out = []
    for episode in dataset.episodes:
        ends = dataset.window_ends(episode.steps, first, stride)
        contact = read_episode(episode, ("contact",))["contact"]
        out.append(steps_to_change(contact)[ends] * episode.attrs["dt"])
    return np.concatenate(out)


def run(args: argparse.Namespace, data: str, window: int, every: int, kind: str) -> dict:
    """Train (or reuse) one model on ``data`` and score it; ``every``: its steps per slow-rate step."""
    first, stride = every * args.first + every - 1, every * args.stride
    out = Path(args.out) / f"{Path(data).name}-w{window}-{kind}"
    if not (out / "card.json").is_file():
        config = TrainConfig(
            data=(data,), model=kind, window=window, first=first, stride=stride,
            eval_stride=stride, epochs=args.epochs, lr=args.lr, seed=args.seed, name=out.name,
        )  # fmt: skip
        train_contact(config, out, progress=args.progress)
    predicted, states, test = predict_split(out, data)
    run = ModelCard.from_json(out / "card.json").training
    wrong = state_contacts(predicted) != state_contacts(states)
    distance = transition_distance(test, first, stride)
    period = every * test.meta.dt  # the slow rate's sample period
    return {
        "rate_hz": round(1 / test.meta.dt), "window": window, "span_ms": round(1000 * window * test.meta.dt),
        "model": kind, "train_windows": run.train_windows, "seconds": run.seconds,
        "test_samples": len(states),
        "near": [float(np.mean(distance[wrong] <= k * period)) for k in (1, 2)],
        "feet_near": float(np.mean(distance <= period)),
        # a foot whose contact changes within one slow period of the instant is right either way
        "tolerant_state_accuracy": float(np.mean(np.all(~wrong | (distance <= period), axis=1))),
        **contact_metrics(predicted, states),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="a dataset collected at the fast rate")
    parser.add_argument("--out", default="runs/sample-rate")
    parser.add_argument("--every", type=int, default=2, help="the slow rate: one fast sample in every")
    parser.add_argument("--models", default="mlp,light_cnn")
    parser.add_argument("--window", type=int, default=10, help="window at the slow rate, steps")
    parser.add_argument("--first", type=int, default=149, help="first window end, slow-rate steps")
    parser.add_argument("--stride", type=int, default=5, help="steps between windows, slow-rate steps")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--progress", action="store_true")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON last")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    slow = Path(args.out) / f"{Path(args.data).name}-every{args.every}"
    if not any(slow.glob("shard-*.h5")):
        start = time.perf_counter()
        decimate(args.data, slow, args.every)
        print(f"{slow}: decimated in {time.perf_counter() - start:.0f} s")
    rows = []
    for kind in args.models.split(","):
        for data, window, every in (
            (str(slow), args.window, 1),
            (args.data, args.window, args.every),
            (args.data, args.every * args.window, args.every),
        ):
            rows.append(run(args, data, window, every, kind))
    print(
        "| model | rate | window | span | state acc. | state acc., ±1 period | leg avg | foot F1 | wrong "
        "feet within 1 / 2 slow periods of a contact change | all feet within 1 period | train windows | "
        "train time |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['model']} | {r['rate_hz']} Hz | {r['window']} | {r['span_ms']} ms | "
            f"{100 * r['state_accuracy']:.2f} | {100 * r['tolerant_state_accuracy']:.2f} | "
            f"{100 * r['leg_avg_accuracy']:.2f} | "
            f"{r['foot_f1_mean']:.4f} | {100 * r['near'][0]:.1f} / {100 * r['near'][1]:.1f} % | "
            f"{100 * r['feet_near']:.1f} % | "
            f"{r['train_windows']} | {r['seconds'] / 60:.1f} min |"
        )
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
