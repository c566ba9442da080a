"""The contact heads: their cost per step by backend, their agreement from step 0 by behaviour, calibration.

    python benchmarks/contact_head.py --head b2,b2-concat --json   # speed: one core, tables, one JSON line
    python benchmarks/contact_head.py --agreement --head b2,b2-concat  # agreement from step 0, by behaviour
    python benchmarks/contact_head.py --calibration     # per-foot ECE on fresh data, temperature scaling
    python benchmarks/contact_head.py --rescore --head b2,b2-mlp  # cards' test split again, every step

Speed: the process pins itself to one core, one torch thread and one onnxruntime thread, and counts CPU
time (the best of 7 rounds that time every row in turn, so a shared machine's other load counts little).
Step rows are ``PIObservation(pi_gym/B2-v0)`` steps without and with ``contact_head``; head rows are
``ContactHead.predict`` alone at batch 1 and 64 on real B2 PI observations. Backends: ``torch`` (eager,
under ``torch.inference_mode``, channels-last as the ConcatCNN already runs) and ``onnxruntime`` (the graph
of ``ContactHead.export_onnx``); heads: those ``--head`` lists (bundled names or trained directories). A
LightCNN head also gets a ``tiled graph`` row: the onnxruntime session of its graph as exported before
``PatchHeadGraph`` (the tiles cut in the graph), timed side by side. The step row ``no head, an almost empty
onnxruntime graph called`` is the floor of any head: each step calls a graph of the same inputs that only
averages one image.

Agreement: a head's per-foot agreement (P > 0.5 against the simulator's contacts) on fresh episodes of both
controllers and every behaviour of ``pi-gym collect --behaviour`` (walking, stepping in place, standing,
perturbed by random joint motions and pushes), from an episode's first step (a window of one repeated
sample, as after a reset) on; and over all steps with one step of timing tolerance (a foot whose contact
changes at the step before or after counts as right either way).

Calibration: fresh episodes (a seed the head never saw) collected like its training data; the per-foot
expected calibration error of the head as it is, and after temperature scaling fitted on half the episodes
(by softmax cross-entropy) and measured on the other half.

Rescore: each head's card's ``metrics["test"]`` scored again on its own test split at every step
(:func:`pi_gym.contact.evaluate.rescore`; run from the checkout that holds the card's ``training.data``),
written into its card with this command and the code's commit, the card's ``eval_stride`` set to 1.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from measure import machine, one_core

one_core()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import pi_gym  # noqa: E402
from pi_gym.contact import ContactHead, LightCNN, contact_probabilities  # noqa: E402
from pi_gym.contact.calibration import fit_temperature  # noqa: E402
from pi_gym.contact.evaluate import rescore_card  # noqa: E402
from pi_gym.contact.head import load_model  # noqa: E402
from pi_gym.contact.metrics import expected_calibration_error, steps_to_change  # noqa: E402
from pi_gym.contact.models import predict_logits  # noqa: E402
from pi_gym.provenance import code_version  # noqa: E402
from pi_gym.registration import LOCOMOTION_IDS  # noqa: E402
from pi_gym.sources import WINDOW_KEY  # noqa: E402

torch.set_num_threads(1)
BACKENDS = ("torch", "onnxruntime")
ALL_DOWN = "all feet down"
"""The constant guess the agreement is scored beside: every foot in contact."""


def best_times(fns: dict[str, Callable[[], object]], repeats: int, rounds: int = 7) -> dict[str, float]:
    """Seconds of CPU time per call of each of ``fns``: the best of ``rounds`` interleaved rounds.

    Each round times ``repeats`` calls of every function in turn, so all are measured side by side; CPU time
    (``time.process_time``, one thread) leaves out the time other processes hold the shared core.
    """
    for fn in fns.values():
        fn()
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(rounds):
        for name, fn in fns.items():
            start = time.process_time()
            for _ in range(repeats):
                fn()
            best[name] = min(best[name], (time.process_time() - start) / repeats)
    return best


def env_of(head: ContactHead) -> tuple[str, str]:
    """The robot ``head`` was made for (else its first) and its env id."""
    robot = head.robot or head.card.robots[0]
    return robot, next(i for i, r in LOCOMOTION_IDS.items() if r == robot)


def head_for(name: str, backend: str, robot: str | None) -> ContactHead:
    """The head ``name`` for ``robot``; one made per robot for its card's first robot if none is given."""
    model, card = load_model(name)
    robot = robot or (card.robots[0] if card.made_per_robot else None)
    return ContactHead(model, card, backend=backend, robot=robot)


def speed(names: list[str]) -> dict[str, object]:
    """Cost of each head by backend at batch 1 and 64, and the step cost it adds, side by side."""
    heads = {}
    for name in names:
        for backend in BACKENDS:
            head = head_for(name, backend, None)
            heads[f"{name} ({head.card.model.kind}) / {backend}"] = head
    robot, env_id = env_of(next(iter(heads.values())))
    # the PIs of the first PI head (a head of raw windows has no bounds of its own)
    bounds = next((h.bounds(robot) for h in heads.values() if h.uses_pis), None)
    plain = pi_gym.make(env_id, bounds=bounds)
    obs, _ = plain.reset(seed=0)
    for _ in range(20):
        obs, *_ = plain.step(plain.action_space.sample())
    history = plain.get_wrapper_attr("encoder").pi_encoder
    obs = {**obs, WINDOW_KEY: history.windows()[0]}  # a raw-window head's input
    tiled = {f"{label}, tiled graph": tiled_session(head) for label, head in heads.items()
             if head.backend == "onnxruntime" and isinstance(head.model, LightCNN)}  # fmt: skip
    predict = {}
    for batch in (1, 64):
        batched = {k: np.repeat(v[None], batch, axis=0) for k, v in obs.items()}
        calls = {label: lambda h=head, b=batched: h.predict(b) for label, head in heads.items()}
        images = {s: batched[s] for s in next(iter(heads.values())).signals}
        calls |= {label: lambda s=session, b=images: s.run(None, b) for label, session in tiled.items()}
        for label, seconds in best_times(calls, max(200 // batch, 5)).items():
            predict[f"{label} @ {batch}"] = {"batch": batch, "us_per_call": seconds * 1e6,
                                             "us_per_env": seconds / batch * 1e6}  # fmt: skip
    actions = [plain.action_space.sample() for _ in range(200)]
    envs = {"no head": plain, **{label: pi_gym.make(env_id, contact_head=h) for label, h in heads.items()}}
    signals, empty = next(iter(heads.values())).signals, empty_session(next(iter(heads.values())).signals)

    def stepper(env: gym.Env, after: Callable[[dict], object] = lambda obs: None) -> Callable[[], None]:
        env.reset(seed=0)
        counter = iter(range(10**9))

        def step() -> None:
            obs, _, terminated, truncated, _ = env.step(actions[next(counter) % len(actions)])
            after(obs)
            if terminated or truncated:
                env.reset()

        return step

    steppers = {k: stepper(e) for k, e in envs.items()}
    steppers[FLOOR] = stepper(
        pi_gym.make(env_id, bounds=bounds),
        lambda obs: empty.run(None, {s: obs[s][None] for s in signals}),
    )
    steps = {k: v * 1e6 for k, v in best_times(steppers, 50).items()}
    base = steps["no head"]
    step_rows = {k: {"us_per_step": v, "added": (v - base) / base} for k, v in steps.items()}
    print(f"heads {names}, torch {torch.__version__}, onnxruntime {_ort_version()}, 1 core, 1 thread, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")  # fmt: skip
    print("\n| model / backend @ batch | µs per call | µs per env |\n|---|---:|---:|")
    for k, v in predict.items():
        print(f"| {k} | {v['us_per_call']:.0f} | {v['us_per_env']:.0f} |")
    print(f"\n| {env_id} step, PIObservation + | µs per step | added to the step |\n|---|---:|---:|")
    for k, v in step_rows.items():
        print(f"| {k} | {v['us_per_step']:.0f} | {v['added']:+.0%} |")
    return {"heads": names, "env": env_id, "predict": predict, "step": step_rows}


FLOOR = "no head, an almost empty onnxruntime graph called"
"""The step row that calls a graph of the head's inputs doing next to nothing: the cost of any call."""


def empty_session(signals: tuple[str, ...]) -> object:
    """A one-thread onnxruntime session of a graph of these uint8 images that only averages the first."""
    from onnx import TensorProto, helper

    from pi_gym.contact.onnx import session

    inputs = [helper.make_tensor_value_info(s, TensorProto.UINT8, ["batch", 3, None, None]) for s in signals]
    nodes = [helper.make_node("Cast", [signals[0]], ["x"], to=TensorProto.FLOAT),
             helper.make_node("ReduceMean", ["x"], ["mean"], keepdims=0)]  # fmt: skip
    output = helper.make_tensor_value_info("mean", TensorProto.FLOAT, [])
    graph = helper.make_graph(nodes, "empty", inputs, [output])
    return session(
        helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]).SerializeToString(), 1
    )


def tiled_session(head: ContactHead) -> object:
    """A one-thread onnxruntime session of the head's graph as before ``PatchHeadGraph`` (tiles cut in it)."""
    from pi_gym.contact.onnx import HeadGraph, graph_bytes, session

    examples = {s: np.zeros((1, 3, *(2 * head.window * n for n in head.layout.shape(s)[:2])), np.uint8)
                for s in head.signals}  # fmt: skip
    return session(graph_bytes(HeadGraph(head.model, head.layout, head.temperature), examples, {}), 1)


def _ort_version() -> str:
    import onnxruntime

    return onnxruntime.__version__


def agreement(
    names: list[str], robot: str | None, seconds: float, cycles: int, seed: int, noise: bool = True
) -> dict[str, object]:
    """Per-foot agreement of heads with the simulator, from the first step of fresh episodes, by behaviour.

    Fresh episodes (seed ``seed`` on) are collected with each controller and every behaviour of
    :data:`~pi_gym.datasets.behaviours.BEHAVIOURS` on flat and uneven ground, trot and crawl, friction 1.0
    and 0.2, sensor noise on (or off with ``noise=False``, as pi-gym's envs are by default); every step of
    every episode is scored, its window padded as an env wrapper pads it after a reset
    (``ContactHead.dataset_inputs(first=0)``, tested equal to the wrapper's images and windows). Every head
    of ``names`` (one robot and sample rate, each with its own window and signals) is scored on the same
    episodes, beside the constant guess ``all feet down`` (what a head that detects no lift-off scores).
    """
    from pi_gym.datasets import CollectConfig, RolloutDataset, collect
    from pi_gym.datasets.behaviours import BEHAVIOURS

    heads = {name: head_for(name, "torch", robot) for name in names}
    first = next(iter(heads.values()))
    robot = robot or env_of(first)[0]
    rates = {name: head.control_dt for name, head in heads.items()}
    if len(set(rates.values())) > 1:
        raise ValueError(f"heads scored on the same episodes need one sample rate, got control_dt {rates}")
    spans = {"step 0": (0, 1), "steps 1-4": (1, 5), "steps 5-9": (5, 10), "steps 10+": (10, None),
             "all steps": (0, None)}  # fmt: skip
    shown = [*names, ALL_DOWN]
    agree: dict[str, dict[str, list[np.ndarray]]] = {name: {} for name in shown}
    with tempfile.TemporaryDirectory() as out:
        for controller in ("mpc", "reference"):
            config = CollectConfig(
                robot, terrains=("flat", "uneven"), gaits=("trot", "crawl"), frictions=(1.0, 0.2),
                behaviours=tuple(BEHAVIOURS), seconds=seconds, seed=seed, controller=controller,
                control_dt=first.control_dt, out=f"{out}/{controller}",
                samples=round(cycles * 8 * len(BEHAVIOURS) * seconds / first.control_dt),
                **({} if noise else {"noise": {}}),
            )  # fmt: skip
            collect(config, progress=False, log=lambda _: None)
            datasets = {name: RolloutDataset(config.out, h.window, h.signals) for name, h in heads.items()}
            for i, episode in enumerate(datasets[names[0]].episodes):
                label = f"{controller} / {episode.attrs['behaviour']}"
                for name, head in heads.items():
                    x, contact = head.dataset_inputs(datasets[name].subset([i]), robot, first=0)
                    agrees = (head.probabilities(x) > 0.5) == contact
                    near_change = steps_to_change(contact) <= 1
                    agree[name].setdefault(label, []).append(np.stack([agrees, near_change]))
                agree[ALL_DOWN].setdefault(label, []).append(np.stack([contact, near_change]))
    rows = {
        name: {
            label: {
                span: float(np.mean(np.concatenate([e[0, a:b] for e in episodes])))
                for span, (a, b) in spans.items()
            }
            # a foot whose contact changes at the step before or after counts as right either way
            | {"all steps, ±1 step": float(np.mean(np.concatenate([e[0] | e[1] for e in episodes])))}
            | {"episodes": len(episodes)}
            for label, episodes in by_label.items()
        }
        for name, by_label in agree.items()
    }
    spans["all steps, ±1 step"] = (0, None)
    print(
        f"\nper-foot agreement with the simulator on {robot}, fresh episodes (seed {seed} on, noise {noise})"
    )
    print(
        "| controller / behaviour | head | episodes | "
        + " | ".join(spans)
        + " |\n|---|---|---:|"
        + "---:|" * len(spans)
    )
    for label in rows[names[0]]:
        for name in shown:
            row = rows[name][label]
            print(
                f"| {label} | {name} | {row['episodes']} | "
                + " | ".join(f"{row[s]:.1%}" for s in spans)
                + " |"
            )
    return {
        "heads": names,
        "robot": robot,
        "seed": seed,
        "seconds": seconds,
        "noise": noise,
        "agreement": rows,
    }


def calibration(name: str, robot: str | None, samples: int, seed: int) -> dict[str, object]:
    """Per-foot ECE of the head on fresh data, before and after temperature scaling."""
    from pi_gym.datasets import CollectConfig, RolloutDataset, collect, contact_state

    head = head_for(name, "torch", robot)
    robot = robot or env_of(head)[0]
    with tempfile.TemporaryDirectory() as out:
        config = CollectConfig(
            robot, terrains=("flat", "uneven", "stairs"), gaits=("trot", "crawl"), frictions=(1.0, 0.2),
            samples=samples, seconds=10.0, seed=seed, control_dt=head.control_dt, out=out,
        )  # fmt: skip
        collect(config, progress=False, log=lambda _: None)
        parts = RolloutDataset(out, head.window, head.signals).split((0.5, 0.5), seed=0)
        (fit_x, fit_contact), (x, contact) = (head.dataset_inputs(p, robot, None, 5) for p in parts)
    fit_logits, logits = (predict_logits(head.model, torch.from_numpy(a)) for a in (fit_x, x))
    temperature = fit_temperature(fit_logits, torch.as_tensor(contact_state(fit_contact)))
    legs = head.legs
    # the logits as they are, at the card's temperature (the head's probabilities) where it has one, and at
    # the one fitted on the other half of the fresh episodes
    temperatures = (
        {"T = 1": 1.0}
        | ({f"the card's T = {head.temperature}": head.temperature} if head.temperature != 1.0 else {})
        | {f"fitted here, T = {temperature}": temperature}
    )
    rows = {}
    for label, t in temperatures.items():
        p = contact_probabilities(logits / t, len(legs)).numpy()
        rows[label] = {
            **expected_calibration_error(p, contact, legs),
            "accuracy": float(((p > 0.5) == contact).mean()),
        }
    print(f"\nhead {name!r}: per-foot ECE on {len(contact)} fresh windows of {robot} (seed {seed}); "
          f"temperature fitted on {len(fit_contact)} windows of other episodes")  # fmt: skip
    print(
        "| probabilities | "
        + " | ".join(legs)
        + " | mean | foot accuracy |\n|---|"
        + "---:|" * (len(legs) + 2)
    )
    for label, row in rows.items():
        print(
            f"| {label} | "
            + " | ".join(f"{row[leg]:.4f}" for leg in (*legs, "mean"))
            + f" | {row['accuracy']:.2%} |"
        )
    return {"head": name, "robot": robot, "seed": seed, "windows": len(contact), "temperature": temperature,
            "ece": rows}  # fmt: skip


def rescored(names: list[str], command: str) -> dict[str, object]:
    """Each head's card's test metrics scored again at every step, into its card: tables of old and new.

    :func:`~pi_gym.contact.evaluate.rescore_card` of each head; a bundled head's card is this checkout's.
    """
    rows, code = {}, code_version()  # of the code before the first card is written
    for name in names:
        start = time.perf_counter()
        rows[name] = {**rescore_card(name, command, code), "seconds": time.perf_counter() - start}
    print(
        "\n| head | state accuracy, strided | every step | foot F1, strided | every step | windows, strided "
        "| every step | test episodes |\n|---|---:|---:|---:|---:|---:|---:|---:|"
    )
    for name, row in rows.items():
        was, now = row["strided"], row["every_step"]
        print(
            f"| {name} | {was['state_accuracy']:.2%} | {now['state_accuracy']:.2%} "
            f"| {was['foot_f1_mean']:.4f} | {now['foot_f1_mean']:.4f} | {was['samples']} | {now['samples']} "
            f"| {now['episodes']} |"
        )
    print(
        "\n| head | directory | state accuracy, every step | foot F1 | windows | test episodes |"
        "\n|---|---|---:|---:|---:|---:|"
    )
    for name, row in rows.items():
        for data, part in row["every_step"]["by_data"].items():
            print(
                f"| {name} | {data} | {part['state_accuracy']:.2%} | {part['foot_f1_mean']:.4f} "
                f"| {part['samples']} | {part['episodes']} |"
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--head", default="b2", help="heads (names or directories), comma-separated; one for --calibration"
    )
    parser.add_argument(
        "--robot",
        default=None,
        help="robot (default: the head's first, for which a head made per robot is made)",
    )
    parser.add_argument(
        "--agreement", action="store_true", help="measure agreement from step 0, by behaviour"
    )
    parser.add_argument("--seconds", type=float, default=4.0, help="episode length for --agreement")
    parser.add_argument("--no-noise", action="store_true", help="--agreement without sensor noise")
    parser.add_argument("--cycles", type=int, default=2, help="episodes per configuration for --agreement")
    parser.add_argument("--calibration", action="store_true", help="measure ECE and temperature scaling")
    parser.add_argument("--samples", type=int, default=20_000, help="fresh steps for --calibration")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the fresh episodes (default: 1000 --calibration, 2000 --agreement)",
    )
    parser.add_argument(
        "--rescore", action="store_true", help="score the cards' test split at every step, into the cards"
    )
    parser.add_argument("--json", action="store_true", help="end with the results as one JSON line")
    args = parser.parse_args()
    heads = args.head.split(",")
    if args.calibration and len(heads) > 1:
        parser.error(f"--calibration measures one head, got --head {args.head}")
    results = machine()
    if args.agreement:
        seed = 2000 if args.seed is None else args.seed
        results["agreement"] = agreement(
            heads, args.robot, args.seconds, args.cycles, seed, not args.no_noise
        )
    if args.calibration:
        seed = 1000 if args.seed is None else args.seed
        results["calibration"] = calibration(args.head, args.robot, args.samples, seed)
    if args.rescore:
        script = Path(sys.argv[0]).resolve().relative_to(Path(__file__).resolve().parents[1])
        command = shlex.join(["python", str(script), *sys.argv[1:]])  # relative to its checkout
        results["rescore"] = rescored(heads, command)
    if not (args.agreement or args.calibration or args.rescore):
        results["speed"] = speed(heads)
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
