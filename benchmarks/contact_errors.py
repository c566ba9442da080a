r"""Where contact heads' wrong feet lie, on the same steps of the same test (or validation) episodes.

Every model of ``--models`` (bundled heads' names or ``pi-gym train-contact`` directories, each with its
own window, signals and ``lead``) is scored on the same labelled steps of the test episodes (or the
``--split`` given) of each ``--data`` directory: from step ``--first``, every ``--stride`` steps (default
every step: a stride that a gait's period divides would score one phase of it), up to the last step that
every model labels (a model of lead ``L``, an offline labeller that also sees ``L`` later samples, labels
none of an episode's last ``L`` steps). A foot's prediction is its bit of the model's most probable
contact state, as ``pi-gym eval-contact`` scores it. The tables:

- per model: state accuracy, per-foot accuracy, and per-foot accuracy where a foot whose contact changes at
  the step before or after counts as right either way (timing within one step);
- where each model's wrong feet lie: at a sample next to that foot's contact change (a touchdown or a
  lift-off one step away), two steps from one, or further from any change: in stance with the foot sliding
  (faster than ``--slip`` m/s at its contact point, the datasets' slip statistic), in stance, or in the air;
- the first model's per-foot accuracy by behaviour, and by terrain, gait and friction.

The models must share their test split (split fractions, seed and gait filter), so that they read the same
episodes.

    D=data/cross-mpc3; python benchmarks/contact_errors.py --models quadrupeds-mlp,runs/heads/lead5 \
        --data $D/b2,$D/go1,$D/go2,$D/aliengo,$D/mini_cheetah

``data/cross-mpc3`` is collected by the commands in docs/results.md ("Cross-robot generalisation");
``runs/heads/lead5`` is any ``pi-gym train-contact`` model, here the quadrupeds-mlp recipe with ``--lead 5``
(docs/contact.md).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from typing import Any

import numpy as np
import torch
from measure import machine
from numpy.typing import NDArray

from pi_gym.contact.card import ModelCard
from pi_gym.contact.head import load_model
from pi_gym.contact.inputs import ModelInput, model_inputs
from pi_gym.contact.metrics import steps_to_change
from pi_gym.contact.models import predict_logits
from pi_gym.contact.windows import card_bounds, load_splits, robot_normalization
from pi_gym.datasets import RolloutDataset, state_contacts
from pi_gym.datasets.statistics import SLIP_SPEED

PLACES = ("next to a change", "two steps from one", "in stance, sliding", "in stance", "in the air")
"""Where a wrong foot lies, in the order of :func:`places`."""


def places(contact: NDArray[np.bool_], distance: NDArray, speed: NDArray, slip: float) -> NDArray[np.int64]:
    """Index into :data:`PLACES` of each foot sample, from its contact, steps to a change and foot speed.

    Example:
        >>> contact = np.array([[True], [True], [True], [True], [False]])
        >>> speed = np.array([[0.2], [0.0], [0.0], [0.0], [0.0]])
        >>> places(contact, steps_to_change(contact), speed, 0.1)[:, 0].tolist()
        [2, 3, 1, 0, 0]
    """
    far = np.where(contact, np.where(speed > slip, 2, 3), 4)
    return np.where(distance == 0.5, 0, np.where(distance == 1.5, 1, far))


def model_predictions(
    name: str, model: torch.nn.Module, card: ModelCard, test: RolloutDataset, first: int, stride: int
) -> list[tuple[NDArray[np.intp], NDArray[np.bool_]]]:
    """Per episode of ``test``: the steps a model labels and its per-foot contacts there ``(n, n_legs)``."""
    lead = card.training.config.adaptation.lead
    bounds = card_bounds(card, test) if model.input_kind is ModelInput.PI_TILES else None
    xs = [model_inputs(model.input_kind, test.subset([i]), bounds, first, stride, 0, lead)[0]
          for i in range(len(test.episodes))]  # fmt: skip
    x = np.concatenate(xs)
    if card.normalization:  # each robot by its own statistics, as pi-gym eval-contact reads it
        robot_normalization(model, card, test.robot, x, lambda m: print(f"{name}: {m}"))
    contacts = state_contacts(predict_logits(model, torch.from_numpy(x)).argmax(1).numpy())
    ends = np.cumsum([len(e) for e in xs])[:-1]
    steps = (test.labelled_steps(e.steps, first, stride, 0, lead) for e in test.episodes)
    return list(zip(steps, np.split(contacts, ends), strict=True))


def score(args: argparse.Namespace) -> dict[str, Any]:
    """Every model on the same steps of every directory's test episodes; the numbers of the tables."""
    names = args.models.split(",")
    loaded = {name: load_model(name) for name in names}
    splits = {
        name: (card.training.config.split, card.training.config.split_seed, card.training.config.gaits)
        for name, (_, card) in loaded.items()
    }
    if len(set(map(json.dumps, splits.values()))) > 1:
        raise ValueError(f"the models must share their test split (fractions, seed, gaits), got {splits}")
    first = args.first if args.first is not None else max(card.window - 1 for _, card in loaded.values())
    wrong_at = {name: np.zeros(len(PLACES), dtype=np.int64) for name in names}
    feet_at = np.zeros(len(PLACES), dtype=np.int64)  # every foot sample scored, where it lies
    tolerant = dict.fromkeys(names, 0)
    states_right = dict.fromkeys(names, 0)
    by_condition: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    by_behaviour: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    samples = 0
    for data in args.data.split(","):
        split, seed, gaits = splits[names[0]]
        test = load_splits(data, 10, None, gaits, split, seed)[args.split]  # each model reads it its way
        predictions = {
            name: model_predictions(name, model, card, test.windowed(card.window, card.signals),
                                    first, args.stride)
            for name, (model, card) in loaded.items()
        }  # fmt: skip
        for i, episode in enumerate(test.episodes):
            n = min(len(predictions[name][i][0]) for name in names)
            steps = predictions[names[0]][i][0][:n]
            arrays = test.read(i, ("contact", "foot_speed"))
            contact = arrays["contact"].astype(bool)
            distance = steps_to_change(contact)
            where = places(contact, distance, arrays["foot_speed"], args.slip)[steps]
            truth, near = contact[steps], distance[steps] <= 0.5
            samples += n
            np.add.at(feet_at, where.ravel(), 1)
            for name in names:
                episode_steps, predicted = predictions[name][i]
                if not np.array_equal(episode_steps[:n], steps):
                    raise ValueError(f"{name} labels other steps of episode {i} than the dataset's windows")
                wrong = predicted[:n] != truth
                np.add.at(wrong_at[name], where[wrong], 1)
                tolerant[name] += int(np.sum(~wrong | near))
                states_right[name] += int(np.sum(~wrong.any(axis=1)))
                if name == names[0]:
                    attrs = episode.attrs
                    for table, key in (
                        (by_behaviour, attrs.get("behaviour", "walk")),
                        (by_condition, f"{attrs['terrain']} / {attrs['gait']} / μ {attrs['friction']}"),
                    ):
                        table[key][0] += int(np.sum(~wrong))
                        table[key][1] += wrong.size
    feet = int(feet_at.sum())
    return {
        "models": {
            name: {
                "state_accuracy": states_right[name] / samples,
                "foot_accuracy": 1 - wrong_at[name].sum() / feet,
                "foot_accuracy_within_1_step": tolerant[name] / feet,
                "wrong_feet": dict(zip(PLACES, wrong_at[name].tolist(), strict=True)),
            }
            for name in names
        },
        "feet": dict(zip(PLACES, feet_at.tolist(), strict=True)),
        "by_behaviour": {k: right / total for k, (right, total) in sorted(by_behaviour.items())},
        "by_condition": {k: right / total for k, (right, total) in sorted(by_condition.items())},
        "samples": samples,
        "first": first,
        "stride": args.stride,
        "slip": args.slip,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", required=True, help="bundled heads or train-contact directories")
    parser.add_argument("--data", required=True, help="dataset directories, comma-separated")
    parser.add_argument("--split", choices=("train", "val", "test"), default="test", help="episodes scored")
    parser.add_argument("--first", type=int, default=None, help="first labelled step (default: window - 1)")
    parser.add_argument("--stride", type=int, default=1, help="steps between labelled steps (1: every step)")
    parser.add_argument(
        "--slip", type=float, default=SLIP_SPEED, help="a stance foot faster than this (m/s) slides"
    )
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    result = score(args)
    models, feet = result["models"], result["feet"]
    print(
        f"{result['samples']} labelled steps of the {args.split} episodes (from step {result['first']}, "
        f"every {result['stride']})"
    )
    print("| model | state acc. | per-foot acc. | per-foot acc., ±1 step |\n|---|---:|---:|---:|")
    for name, m in models.items():
        print(
            f"| {name} | {100 * m['state_accuracy']:.2f} % | {100 * m['foot_accuracy']:.2f} % | "
            f"{100 * m['foot_accuracy_within_1_step']:.2f} % |"
        )
    total = sum(feet.values())
    print("\nwrong feet, % of all feet (share of the model's wrong feet)")
    print("| model | " + " | ".join(PLACES) + " |\n|---|" + "---:|" * len(PLACES))
    print("| all feet there | " + " | ".join(f"{100 * feet[p] / total:.1f} %" for p in PLACES) + " |")
    for name, m in models.items():
        wrong = sum(m["wrong_feet"].values())
        cells = (
            f"{100 * m['wrong_feet'][p] / total:.2f} ({100 * m['wrong_feet'][p] / max(wrong, 1):.0f} %)"
            for p in PLACES
        )
        print(f"| {name} | " + " | ".join(cells) + " |")
    for table, title in (("by_behaviour", "behaviour"), ("by_condition", "terrain / gait / friction")):
        print(f"\nper-foot accuracy of {next(iter(models))} by {title}")
        print(f"| {title} | per-foot acc. |\n|---|---:|")
        for key, accuracy in result[table].items():
            print(f"| {key} | {100 * accuracy:.2f} % |")
    print(json.dumps({**machine(), "data": args.data.split(","), **result}))


if __name__ == "__main__":
    main()
