"""Cross-robot generalisation of the PI contact head: train on four robots, test on the fifth.

Every robot's dataset lives in ``--data/<robot>`` (written by ``pi-gym collect``). The held-out robot is
tested on all its episodes, its PIs encoded with each of ``--held-out-bounds``: ``own``, percentile bounds of
its own signals (a calibration that needs no labels, as a user would run on a new robot), and ``froude``, the
training robots' bounds carried to its size by dynamic similarity (:func:`pi_gym.bounds.froude_scaled` by
leg length and mass, averaged over the four; no data of the new robot needed). The same model is also tested
on the test splits of the four it was trained on, for reference. Finished runs in ``--out`` are skipped;
one of another model, signals or seed is refused.
``--describe`` prints each robot's size, gait frequency and signal spreads first. ``--model`` trains
another kind than the ConcatCNN; a model of raw windows (``mlp``) has no bounds, so its held-out rows are
``training`` (the windows normalized with the training robots' mean and std, as the model was saved) and
``own`` (with the held-out robot's own, the raw-window counterpart of own-signal bounds: no labels needed);
``--normalize per_robot`` trains it (and the teacher of ``--adapt``) on each robot normalized by its own
statistics, as PI bounds are per robot, so that only ``own`` is left.

The robots' models do not share one sign convention for the joints: mini_cheetah's hip and knee
flexion-extension axes point to the robot's right (-y of the base), the Unitree robots' to its left, so the
same knee bend is a positive angle on one and a negative one on the other. ``--joint-axes canonical``
trains and tests on copies of the datasets (written under ``--out``) whose joint signals are measured about
one convention, HAA about +x and HFE and KFE about +y of the base frame. ``--signals`` trains on a subset
of the six signals (which of them carry across robots), ``--seed`` sets the training seed and
``--split-seed`` the split of every robot's episodes.

``--adapt`` adds label-free adaptation to the held-out robot, as a user would adapt a head to a new robot
from its logs: a raw-window MLP teacher whose windows (``--teacher-window``) end ``--teacher-lead`` steps
after the step it labels is trained on the four robots; it labels the held-out robot's train and validation
episodes (normalized with their own statistics; their contacts are never read), and the model trains on
them beside the four robots' (``pi-gym train-contact --unlabelled --teacher``). Both the model without and
with adaptation are then scored on the held-out robot's test episodes, with the bounds of its train episodes.
``--rounds`` > 1 repeats it: each round's teacher is trained beside the held-out robot's episodes labelled
by the last round's teacher, so that it has read the new robot, and labels them again for that round's
model. ``--teachers`` > 1 labels by a vote instead: that many teachers, trained with seeds ``--seed``,
``--seed`` + 100, ..., give each window the state of their mean probabilities. Every teacher and model is
scored on the same test episodes. ``--teacher-confidence`` keeps only the held-out windows whose label has a
mean probability of at least it. ``--ceiling`` also trains the model on every robot's labels, the held-out
one's included, and scores it on each held-out robot's test episodes: what true labels would give.

    python benchmarks/cross_robot.py --data data/cross-mpc3 --out runs/cross --held-out go1

``--data`` holds one dataset folder per robot; docs/results.md ("Cross-robot generalisation") has the
``pi-gym collect`` commands of ``data/cross-mpc3``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import mujoco
import numpy as np
import torch

from pi_gym.bounds import Bounds, froude_scaled, leg_lengths
from pi_gym.cli import add_renamed_option
from pi_gym.contact import ModelCard, ModelInput, contact_metrics, load_model
from pi_gym.contact.adaptation import teacher_states
from pi_gym.contact.evaluate import evaluate_model
from pi_gym.contact.fit import trained_or_reused
from pi_gym.contact.inputs import model_inputs
from pi_gym.contact.models import get_model, predict_logits
from pi_gym.contact.recipe import NORMALIZATIONS, TrainConfig
from pi_gym.contact.windows import Selection, load_dataset, load_splits, split_inputs
from pi_gym.datasets import RolloutDataset
from pi_gym.datasets.format import shard_paths
from pi_gym.envs.robots import get_robot
from pi_gym.provenance import provenance
from pi_gym.records import folder_written_whole
from pi_gym.signals import DEFAULT_SIGNALS

ROBOTS = ("b2", "go1", "go2", "aliengo", "mini_cheetah")
HELD_OUT_BOUNDS = ("own", "froude")


def robot_size(dataset: RolloutDataset) -> tuple[float, float]:
    """Mean leg length (m) and total mass (kg) of a dataset's robot, from its MuJoCo model."""
    model = mujoco.MjModel.from_xml_path(str(get_robot(dataset.robot).xml))
    return float(np.mean(list(leg_lengths(model, dataset.layout).values()))), float(model.body_subtreemass[0])


def joint_axis_signs(dataset: RolloutDataset) -> np.ndarray:
    """+1 or -1 per signal of the files: -1 on joint signals whose axis opposes HAA +x, HFE and KFE +y."""
    model = mujoco.MjModel.from_xml_path(str(get_robot(dataset.robot).xml))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    names, signs = list(dataset.file_layout.feature_names), np.ones(len(dataset.file_layout.feature_names))
    for leg in dataset.layout.morphology.legs:
        for channel, joint, axis in zip(("HAA", "HFE", "KFE"), leg.joints, ((1, 0, 0), (0, 1, 0), (0, 1, 0)),
                                        strict=True):  # fmt: skip
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            sign = np.sign(np.dot(axis, data.xmat[model.jnt_bodyid[j]].reshape(3, 3) @ model.jnt_axis[j]))
            for signal in ("joint_pos", "joint_vel", "joint_torque"):
                if f"{signal}/{leg.name}/{channel}" in names:
                    signs[names.index(f"{signal}/{leg.name}/{channel}")] = sign
    return signs


def canonical_copy(src: Path, dst: Path) -> Path:
    """``src``'s shards with joint signals about the canonical axes (:func:`joint_axis_signs`) in ``dst``."""
    signs = joint_axis_signs(load_dataset(src, 10, None))
    if (signs > 0).all():
        return src
    if not dst.is_dir():
        with folder_written_whole(dst) as partial:
            for shard in shard_paths(src):
                shutil.copyfile(shard, partial / shard.name)
                with h5py.File(partial / shard.name, "r+") as f:
                    for episode in f["episodes"].values():
                        for field in ("signals", "clean_signals"):
                            episode[field][...] = episode[field][...] * signs.astype(np.float32)
    return dst


def froude_bounds(card: ModelCard, dataset: RolloutDataset, sizes: dict[str, tuple[float, float]]) -> Bounds:
    """The mean of the card's robots' bounds, each carried to the size of ``dataset``'s robot."""
    length, mass = sizes[dataset.robot]
    scaled = [froude_scaled(card.bounds[r], length / sizes[r][0], mass / sizes[r][1]) for r in card.robots]
    values = {
        s: tuple(np.mean([b.values[s][k] for b in scaled], axis=0) for k in (0, 1)) for s in scaled[0].values
    }
    meta = {"robot": dataset.robot, "from": list(card.robots)}
    return Bounds(values, dict.fromkeys(values, "froude"), meta)


def own_normalized(model_dir: Path, data: Path, split: str = "all") -> dict:
    """Metrics of a raw-window model on ``split`` of ``data``, normalized with their own mean and std.

    The windows are those :func:`evaluate_model` scores (:func:`~pi_gym.contact.train.split_inputs`).
    """
    model, card = load_model(model_dir)
    x, states, _ = split_inputs(model, card, Selection(data, split))
    x = torch.from_numpy(x)
    model.normalize(x)
    return contact_metrics(predict_logits(model, x).argmax(1).numpy(), states)


def vote_metrics(teachers: list[Path], data: Path, split: str = "test", confidence: float = 0.0) -> dict:
    """Metrics of the teachers' vote on ``split`` of ``data``, on the windows it labels, and their share.

    The windows are the first teacher's (its card's split, first step and strides) that all the teachers
    label, with ``confidence`` those whose state has at least that mean probability
    (:func:`~pi_gym.contact.train.teacher_states`); ``kept`` is their share of the windows all label. One
    teacher's score here is the one :func:`own_normalized` gives it.
    """
    card = ModelCard.from_json(teachers[0] / "card.json")
    t = card.training.config
    splitting = (t.gaits, t.split, t.split_seed, t.adaptation.jitter)
    part = load_splits(data, card.window, card.signals, *splitting)[split]
    windows = (t.first, t.eval_stride or t.stride, t.reset_steps)
    every = teacher_states(teachers, part, *windows, log=lambda _: None)[1]
    states, labelled = teacher_states(teachers, part, *windows, log=lambda _: None, confidence=confidence)
    if not labelled.any():
        raise SystemExit(
            f"the teachers give no window of {data} ({split} split) a state of p >= {confidence}"
        )
    truth = model_inputs(ModelInput.RAW_WINDOWS, part, None, *windows)[1]
    return contact_metrics(states, truth[labelled]) | {"kept": float(labelled.sum() / every.sum())}


def in_round(name: str, k: int) -> str:
    """``name`` of adaptation round ``k``: as before for round 1, ``", round k"`` after it."""
    return name + (f", round {k}" if k > 1 else "")


def finished_or_trained(config: TrainConfig, out: Path) -> ModelCard:
    """The card of ``config``'s run in ``out`` (:func:`~pi_gym.contact.trained_or_reused`).

    Raises:
        SystemExit: If ``out`` holds a finished run of another config (the settings that differ named).
    """
    try:
        return trained_or_reused(config, out)
    except ValueError as err:
        raise SystemExit(str(err)) from None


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
    parser.add_argument("--data", default="data/cross-mpc3", help="one dataset folder per robot")
    parser.add_argument("--out", default="runs/cross")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="the robots of the protocol")
    parser.add_argument("--held-out", default=None, help="comma-separated robots to hold out (default: each)")
    parser.add_argument("--held-out-bounds", default=",".join(HELD_OUT_BOUNDS), help="own and/or froude")
    parser.add_argument("--stride", type=int, default=10)
    parser.add_argument(
        "--eval-stride", type=int, default=None, help="steps between test windows (default: --stride)"
    )
    parser.add_argument(
        "--jitter", type=int, default=None, help="seed of window offsets within strides (TrainConfig.jitter)"
    )
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--joint-axes", choices=("native", "canonical"), default="native")
    parser.add_argument(
        "--model", default="concat_cnn", help="the model kind to train (pi-gym train-contact's)"
    )
    parser.add_argument("--describe", action="store_true", help="print each robot's gait and signals first")
    parser.add_argument(
        "--signals", default=",".join(DEFAULT_SIGNALS), help="comma-separated signals the model sees"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of initialisation, shuffling and dropout")
    parser.add_argument("--split-seed", type=int, default=0, help="seed of the split by episode")
    parser.add_argument(
        "--adapt", action="store_true",
        help="also train the model beside the held-out robot's train and val episodes labelled by a teacher "
        "(no contact of the held-out robot read); score both on its test episodes",
    )  # fmt: skip
    parser.add_argument(
        "--teacher-window", type=int, default=20, help="the teacher's window (raw-window MLP)"
    )
    parser.add_argument("--teacher-lead", type=int, default=10, help="later samples the teacher sees")
    parser.add_argument("--unlabelled-stride", type=int, default=5, help="steps between the held-out windows")
    parser.add_argument(
        "--rounds", type=int, default=1,
        help="rounds of adaptation: each round's teacher is trained beside the last one's labels",
    )  # fmt: skip
    parser.add_argument(
        "--teachers", type=int, default=1,
        help="teachers of --adapt (seeds --seed, --seed + 100, ...) whose mean probabilities label by vote",
    )  # fmt: skip
    parser.add_argument(
        "--teacher-confidence", type=float, default=0.0,
        help="keep the held-out windows whose label the teachers give at least this mean probability",
    )  # fmt: skip
    parser.add_argument(
        "--average-last", type=int, default=0,
        help="every model keeps the mean of its last this many epochs' weights (0: its best epoch's)",
    )  # fmt: skip
    parser.add_argument(
        "--ceiling", action="store_true",
        help="also score a model trained on every robot's labels on each held-out robot's test episodes",
    )  # fmt: skip
    normalize = parser.add_argument(
        "--normalize", choices=NORMALIZATIONS, default="pooled",
        help="raw-window models (the MLP, the teacher): one mean and std of all robots, or each robot's own",
    )  # fmt: skip
    add_renamed_option(parser, "--standardise", normalize)  # its name in runs before the rename
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    kinds = args.held_out_bounds.split(",")
    if set(kinds) - set(HELD_OUT_BOUNDS):
        parser.error(f"--held-out-bounds takes some of {HELD_OUT_BOUNDS}, got {args.held_out_bounds}")
    raw = get_model(args.model).input_kind is not ModelInput.PI_TILES
    if args.normalize == "per_robot" and not (raw or args.adapt):
        parser.error(
            "--normalize per_robot scales raw windows: a PI model has none (its teacher with --adapt has)"
        )
    if args.rounds < 1 or (args.rounds > 1 and not args.adapt):
        parser.error(f"--rounds counts the rounds of --adapt, >= 1; got {args.rounds} (--adapt {args.adapt})")
    if args.teachers < 1 or (args.teachers > 1 and (not args.adapt or args.rounds > 1)):
        parser.error(
            f"--teachers counts the teachers of one round of --adapt, >= 1; got {args.teachers} "
            f"(--adapt {args.adapt}, --rounds {args.rounds})"
        )
    if raw:  # a model of raw windows encodes nothing: its normalization instead
        kinds = ["own"] if args.normalize == "per_robot" else ["training", "own"]
    robots = args.robots.split(",")
    dirs = {r: Path(args.data) / r for r in robots}
    if args.joint_axes == "canonical":
        dirs = {r: canonical_copy(d, Path(args.out) / "canonical-data" / r) for r, d in dirs.items()}
    datasets = {r: load_dataset(d, 10, None) for r, d in dirs.items()}
    sizes = {r: robot_size(d) for r, d in datasets.items()}
    if args.describe:
        print("| robot | leg length (m) | mass (kg) | trot: touchdowns/s (cycles per window) | duty | crawl: "
              "touchdowns/s | duty | LF HFE (rad): p1 / p50 / p99 | LF KFE (rad) | LF KFE (rad/s) | "
              "LF foot x (m/s) | base roll rate (rad/s) |")  # fmt: skip
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r, d in datasets.items():
            print(describe(d, sizes[r]))
    rows = []
    held_outs = args.held_out.split(",") if args.held_out else robots
    ceiling = Path(args.out) / "with-all"
    for held_out in held_outs:
        train_robots = [r for r in robots if r != held_out]
        out = Path(args.out) / f"without-{held_out}"
        config = TrainConfig(
            data=tuple(str(dirs[r]) for r in train_robots), model=args.model, stride=args.stride,
            epochs=args.epochs, lr=args.lr, signals=tuple(args.signals.split(",")), seed=args.seed,
            split_seed=args.split_seed, normalize=args.normalize if raw else "pooled", name=out.name,
            eval_stride=args.eval_stride or args.stride,
        ).adapted(average_last=args.average_last, jitter=args.jitter)  # fmt: skip
        card = finished_or_trained(config, out)
        if args.adapt:
            teaching = replace(config, model="mlp", window=args.teacher_window,
                               normalize=args.normalize).adapted(lead=args.teacher_lead)  # fmt: skip
            beside = {"unlabelled": (str(dirs[held_out]),), "unlabelled_stride": args.unlabelled_stride,
                      "teacher_confidence": args.teacher_confidence}  # fmt: skip
            teacher = Path(args.out) / f"teacher-without-{held_out}"
            voters = [teacher] + [teacher.with_name(f"{teacher.name}-seed-{args.seed + 100 * i}")
                                  for i in range(1, args.teachers)]  # fmt: skip
            for i, voter in enumerate(voters):
                finished_or_trained(replace(teaching, seed=args.seed + 100 * i, name=voter.name), voter)
            teachers = {"test split, teacher": own_normalized(teacher, dirs[held_out], "test")}
            suffix = (f"-vote-{len(voters)}" if len(voters) > 1 else "") + (  # the labels' settings
                f"-confident-{args.teacher_confidence:g}" if args.teacher_confidence else ""
            )
            if len(voters) > 1:
                teachers[f"test split, vote of {len(voters)} teachers"] = vote_metrics(voters, dirs[held_out])
            # with a confidence: how many of the labels the student trains on are kept, how many are right
            if args.teacher_confidence:
                teachers[f"train split, labels kept at {args.teacher_confidence:g}"] = vote_metrics(
                    voters, dirs[held_out], "train", args.teacher_confidence
                )
            adapted_cards = []
            for k in range(1, args.rounds + 1):
                if k > 1:  # a teacher that has read the held-out robot, labelled by the last round's
                    last, teacher = teacher, Path(args.out) / f"teacher-round-{k}-of-{held_out}{suffix}"
                    teacher_card = finished_or_trained(
                        replace(teaching, name=teacher.name).adapted(**beside, teacher=str(last)), teacher
                    )
                    teachers[in_round("test split, teacher", k)] = teacher_card.metrics["test_unlabelled"]
                adapted = Path(args.out) / f"adapted-to-{held_out}{f'-round-{k}' if k > 1 else ''}{suffix}"
                labellers = tuple(map(str, voters)) if k == 1 else (str(teacher),)
                adapted_cards.append(finished_or_trained(
                    replace(config, name=adapted.name).adapted(**beside, teacher=labellers), adapted
                ))  # fmt: skip
            adapted_card = adapted_cards[0]
            if raw:
                before = own_normalized(out, dirs[held_out], "test")
            else:  # the bounds the adapted model has: its unlabelled train episodes'
                before = evaluate_model(out, dirs[held_out], "test", bounds=adapted_card.bounds[held_out])
            held = {
                "test split, own": before,
                **{
                    in_round("test split, adapted", k): c.metrics["test_unlabelled"]
                    for k, c in enumerate(adapted_cards, 1)
                },
            }
        elif raw:
            held = {k: own_normalized(out, dirs[held_out]) if k == "own" else evaluate_model(
                out, dirs[held_out], "all") for k in kinds}  # fmt: skip
        else:
            bounds = {
                k: froude_bounds(card, datasets[held_out], sizes) if k == "froude" else None for k in kinds
            }
            held = {k: evaluate_model(out, dirs[held_out], "all", bounds=b) for k, b in bounds.items()}
        rows.append({"held_out": held_out, "train": train_robots, "held_out_metrics": held,
                     "seen_test_metrics": card.metrics["test"], "seconds": card.training.seconds,
                     "train_windows": card.training.train_windows, "provenance": provenance()})  # fmt: skip
        if args.ceiling:  # the same model knowing every robot's contacts, the held-out one's too
            data = tuple(str(dirs[r]) for r in robots)
            finished_or_trained(replace(config, data=data, name=ceiling.name), ceiling)
            rows[-1]["ceiling"] = {"test split, all robots labelled": evaluate_model(ceiling, dirs[held_out])}
        if args.adapt:  # the adapted models' own, on their rows; the teachers' scores beside them
            rows[-1]["teachers"] = teachers
            for k, c in enumerate(adapted_cards, 1):
                rows[-1][in_round("adapted", k)] = {
                    "seconds": c.training.seconds,
                    "train_windows": c.training.train_windows,
                    "seen_test_metrics": c.metrics["test"],
                }
    (Path(args.out) / f"results-{'-'.join(held_outs)}.json").write_text(json.dumps(rows, indent=1))
    print("| held-out robot | trained on | held-out bounds | state acc. | leg avg acc. | foot F1 | "
          "seen robots: state acc. | foot F1 | train time |")  # fmt: skip
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        for kind, h in r["held_out_metrics"].items():
            run = r["adapted" + kind.split("adapted", 1)[1]] if "adapted" in kind else r
            s = run["seen_test_metrics"]
            print(
                f"| {r['held_out']} | {', '.join(r['train'])} | {kind} | {100 * h['state_accuracy']:.2f} | "
                f"{100 * h['leg_avg_accuracy']:.2f} | {h['foot_f1_mean']:.4f} | "
                f"{100 * s['state_accuracy']:.2f} | {s['foot_f1_mean']:.4f} | {run['seconds'] / 60:.1f} min |"
            )
        for kind, h in {**r.get("teachers", {}), **r.get("ceiling", {})}.items():  # on the same episodes
            print(f"| {r['held_out']} | {', '.join(r['train'])} | {kind} | {100 * h['state_accuracy']:.2f} | "
                  f"{100 * h['leg_avg_accuracy']:.2f} | {h['foot_f1_mean']:.4f} | - | - | - |")  # fmt: skip


if __name__ == "__main__":
    main()
