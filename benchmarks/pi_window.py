r"""Do PIs add anything to the raw window? The MLP, the PI LightCNN and the two side by side in one model.

On one robot's data the raw-window MLP beats every PI model (docs/results.md). This asks whether the images
carry anything the raw window lacks: a *hybrid* reads both, the LightCNN's fused feature maps and the MLP's
last hidden layer concatenated into one classifier (the models' own layers, trained together from scratch).
All three train on the same windows of the same episodes (Table II's split, stable-ground training, windows
ending from step ``--first`` (149) on, every ``--stride`` (10) steps), are tested on the fused test split,
and run once per seed; the table gives each model's mean and sample standard deviation over the seeds,
then every run.

    python benchmarks/pi_window.py --data data/b2-mpc2 --gaits trot,crawl --seeds 0,1,2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from pi_gym.bounds import Bounds
from pi_gym.contact.fit import fit
from pi_gym.contact.hybrid import MODELS, Pair, build
from pi_gym.contact.inputs import ModelInput, model_inputs
from pi_gym.contact.metrics import contact_metrics
from pi_gym.contact.models import predict_logits
from pi_gym.contact.recipe import TrainConfig
from pi_gym.contact.windows import dataset_bounds, keep_frictions, load_splits

STABLE = (1.0,)
"""The frictions of the training and validation windows (Table II's stable ground)."""


def split_inputs(
    parts: dict, bounds: Bounds, part: str, frictions: tuple[float, ...] | None, first: int, stride: int
) -> tuple[Pair, torch.Tensor]:
    """PI tiles and raw windows of one split (the same windows, so the same labels)."""
    dataset = keep_frictions(parts[part], frictions)
    tiles, states = model_inputs(ModelInput.PI_TILES, dataset, bounds, first, stride)
    windows, same = model_inputs(ModelInput.RAW_WINDOWS, dataset, None, first, stride)
    if not np.array_equal(states, same):
        raise RuntimeError("the PI tiles and the raw windows were read at different steps")
    return Pair(torch.from_numpy(tiles), torch.from_numpy(windows)), torch.from_numpy(states)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/b2-mpc2")
    parser.add_argument("--gaits", default="trot,crawl")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--first", type=int, default=149, help="step at which the first window ends")
    parser.add_argument("--stride", type=int, default=10, help="steps between windows")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", action="store_true", help="also print every run as one JSON line")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    runs = []
    for gait in args.gaits.split(","):
        parts = load_splits(args.data, 10, TrainConfig.signals, (gait,), TrainConfig.split, 0)
        bounds = dataset_bounds(keep_frictions(parts["train"], STABLE))
        train, val, test = (
            split_inputs(parts, bounds, part, frictions, args.first, args.stride)
            for part, frictions in (("train", STABLE), ("val", STABLE), ("test", None))
        )
        print(f"{gait}: {len(train[1])} training, {len(val[1])} validation, {len(test[1])} test windows")
        for seed in (int(s) for s in args.seeds.split(",")):
            config = TrainConfig(data=(args.data,), epochs=args.epochs, lr=args.lr, seed=seed)
            for name in args.models.split(","):
                torch.manual_seed(seed)
                model, reads = build(name, train[0])

                def pick(x: Pair, reads: str = reads) -> Pair | torch.Tensor:
                    return {"tiles": x.tiles, "windows": x.windows, "both": x}[reads]

                start = time.perf_counter()
                fit(model, (pick(train[0]), train[1]), (pick(val[0]), val[1]), config, progress=False)
                minutes = (time.perf_counter() - start) / 60
                states = predict_logits(model, pick(test[0])).argmax(1).numpy()
                m = contact_metrics(states, test[1].numpy())
                runs.append((gait, name, seed, m["state_accuracy"], m["leg_avg_accuracy"], minutes))
                print(
                    f"  {name} seed {seed}: {100 * m['state_accuracy']:.2f} % ({minutes:.1f} min)", flush=True
                )
    print("\n| gait | model | state acc. (mean ± std) | leg avg acc. | per seed | train time |")
    print("|---|---|---:|---:|---|---:|")
    for gait in args.gaits.split(","):
        for name in args.models.split(","):
            rows = [r for r in runs if r[:2] == (gait, name)]
            acc, leg = 100 * np.array([r[3] for r in rows]), 100 * np.array([r[4] for r in rows])
            std = acc.std(ddof=1) if len(acc) > 1 else 0.0
            print(
                f"| {gait} | {name} | {acc.mean():.2f} ± {std:.2f} | {leg.mean():.2f} | "
                f"{' / '.join(f'{a:.2f}' for a in acc)} | {np.mean([r[5] for r in rows]):.1f} min |"
            )
    if args.json:
        keys = ("gait", "model", "seed", "state_accuracy", "leg_avg_accuracy", "minutes")
        print(json.dumps([dict(zip(keys, r, strict=True)) for r in runs]))


if __name__ == "__main__":
    main()
