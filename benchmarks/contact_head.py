"""The contact head: its cost per step by backend, its first steps after a reset, its calibration.

    python benchmarks/contact_head.py --json            # speed: one core, tables, then one JSON line
    python benchmarks/contact_head.py --first-steps     # per-foot agreement right after reset
    python benchmarks/contact_head.py --calibration     # per-foot ECE on fresh data, temperature scaling

Speed: the process pins itself to one core, one torch thread and one onnxruntime thread, and counts CPU
time (the best of 7 rounds that time every row in turn, so a shared machine's other load counts little).
Step rows are ``PIObservation(pi_gym/B2-v0)`` steps without and with ``contact_head``; head rows are
``ContactHead.predict`` alone at batch 1 and 64 on real B2 PI observations. Backends: ``torch`` (eager,
under ``torch.inference_mode``, channels-last as the ConcatCNN already runs) and ``onnxruntime`` (the graph
of ``ContactHead.export_onnx``); models: the bundled head, and an untrained ``LightCNN`` of the same inputs
(its cost, not its accuracy).

First steps: the bundled head's per-foot agreement (P > 0.5 against the simulator's contacts) over the first
steps after a reset, over several seeds: standing (zero action), small random joint motions (uniform actions
of 0.1 rad) and trotting (the reference gait controller).

Calibration: fresh episodes (a seed the head never saw) collected like its training data; the per-foot
expected calibration error of the head as it is, and after temperature scaling fitted on half the episodes
(by softmax cross-entropy) and measured on the other half.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable

os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
os.environ["NUMBA_NUM_THREADS"] = "1"

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import pi_gym  # noqa: E402
from pi_gym.contact import ContactHead, LightCNN, contact_probabilities  # noqa: E402
from pi_gym.contact.calibration import calibration_errors, fit_temperature  # noqa: E402
from pi_gym.envs import LocomotionEnv  # noqa: E402
from pi_gym.envs.gaits import GaitController  # noqa: E402
from pi_gym.registration import LOCOMOTION_IDS  # noqa: E402

torch.set_num_threads(1)
BACKENDS = ("torch", "onnxruntime")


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


def light_head(head: ContactHead, backend: str) -> ContactHead:
    """An untrained LightCNN head with ``head``'s inputs and card (for timing only)."""
    torch.manual_seed(0)
    model = LightCNN(head.model.config["n_images"], head.model.config["image_size"])
    card = {
        **head.card,
        "name": "light_cnn (untrained)",
        "model": {"kind": model.kind, "config": model.config},
    }
    return ContactHead(model, card, backend=backend)


def env_of(head: ContactHead) -> tuple[str, str]:
    """The first robot of ``head`` and its env id."""
    robot = head.card["robots"][0]
    return robot, next(i for i, r in LOCOMOTION_IDS.items() if r == robot)


def speed(name: str) -> dict[str, object]:
    """Head cost by model and backend at batch 1 and 64, and the step cost it adds, side by side."""
    heads = {
        f"{model} / {backend}": (
            ContactHead.from_pretrained(name, backend=backend)
            if model == name
            else light_head(ContactHead.from_pretrained(name), backend)
        )
        for model in (name, "light_cnn")
        for backend in BACKENDS
    }
    robot, env_id = env_of(next(iter(heads.values())))
    plain = pi_gym.make(env_id, bounds=next(iter(heads.values())).bounds(robot))
    obs, _ = plain.reset(seed=0)
    for _ in range(20):
        obs, *_ = plain.step(plain.action_space.sample())
    predict = {}
    for batch in (1, 64):
        batched = {k: np.repeat(v[None], batch, axis=0) for k, v in obs.items()}
        calls = {label: lambda h=head, b=batched: h.predict(b) for label, head in heads.items()}
        for label, seconds in best_times(calls, max(200 // batch, 5)).items():
            predict[f"{label} @ {batch}"] = {"batch": batch, "us_per_call": seconds * 1e6,
                                             "us_per_env": seconds / batch * 1e6}  # fmt: skip
    actions = [plain.action_space.sample() for _ in range(200)]
    envs = {"no head": plain, **{label: pi_gym.make(env_id, contact_head=h) for label, h in heads.items()}}

    def stepper(env: gym.Env) -> Callable[[], None]:
        env.reset(seed=0)
        counter = iter(range(10**9))

        def step() -> None:
            _, _, terminated, truncated, _ = env.step(actions[next(counter) % len(actions)])
            if terminated or truncated:
                env.reset()

        return step

    steps = {k: v * 1e6 for k, v in best_times({k: stepper(e) for k, e in envs.items()}, 50).items()}
    base = steps["no head"]
    step_rows = {k: {"us_per_step": v, "added": (v - base) / base} for k, v in steps.items()}
    print(f"head {name!r}, torch {torch.__version__}, onnxruntime {_ort_version()}, 1 core, 1 thread, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")  # fmt: skip
    print("\n| model / backend @ batch | µs per call | µs per env |\n|---|---:|---:|")
    for k, v in predict.items():
        print(f"| {k} | {v['us_per_call']:.0f} | {v['us_per_env']:.0f} |")
    print(f"\n| {env_id} step, PIObservation + | µs per step | added to the step |\n|---|---:|---:|")
    for k, v in step_rows.items():
        print(f"| {k} | {v['us_per_step']:.0f} | {v['added']:+.0%} |")
    return {"head": name, "env": env_id, "predict": predict, "step": step_rows}


def _ort_version() -> str:
    import onnxruntime

    return onnxruntime.__version__


def first_steps(name: str, robot: str | None, steps: int = 50, seeds: int = 5) -> dict[str, object]:
    """Per-foot agreement of the bundled head over the first ``steps`` steps after reset, by behaviour."""
    head = ContactHead.from_pretrained(name, backend="torch")
    robot = robot or env_of(head)[0]
    spans = {
        "step 0": (0, 1),
        "steps 1-4": (1, 5),
        "steps 5-9": (5, 10),
        f"steps 10-{steps - 1}": (10, steps),
    }
    rows: dict[str, dict[str, float]] = {}
    for behaviour in ("standing", "small random joint motions", "trot"):
        agree = []
        for seed in range(seeds):
            trotting = behaviour == "trot"
            base = LocomotionEnv(robot, command=(0.5, 0.0, 0.0) if trotting else (0.0, 0.0, 0.0),
                                 action_scale=1.0 if trotting else 0.5)  # fmt: skip
            env = pi_gym.PIObservation(base, contact_head=head)
            obs, info = env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            controller = GaitController(base, "trot") if trotting else None
            episode = [(obs["contact"] > 0.5) == info["contact"]]
            for _ in range(steps - 1):
                if controller is not None:
                    action = controller.action()
                elif behaviour == "standing":
                    action = np.zeros(base.action_space.shape)
                else:
                    action = rng.uniform(-0.2, 0.2, base.action_space.shape)  # 0.1 rad at action_scale 0.5
                obs, _, _, _, info = env.step(action)
                episode.append((obs["contact"] > 0.5) == info["contact"])
            agree.append(np.array(episode))
            env.close()
        runs = np.array(agree)  # (seeds, steps, legs)
        rows[behaviour] = {span: float(runs[:, a:b].mean()) for span, (a, b) in spans.items()}
    print(f"\nhead {name!r} on {robot}: per-foot agreement after reset ({seeds} seeds)")
    print("| behaviour | " + " | ".join(spans) + " |\n|---|" + "---:|" * len(spans))
    for behaviour, row in rows.items():
        print(f"| {behaviour} | " + " | ".join(f"{v:.1%}" for v in row.values()) + " |")
    return {"head": name, "robot": robot, "seeds": seeds, "agreement": rows}


def calibration(name: str, robot: str | None, samples: int, seed: int) -> dict[str, object]:
    """Per-foot ECE of the head on fresh data, before and after temperature scaling."""
    from pi_gym.datasets import CollectConfig, RolloutDataset, collect, contact_state

    head = ContactHead.from_pretrained(name, backend="torch")
    robot = robot or env_of(head)[0]
    with tempfile.TemporaryDirectory() as out:
        config = CollectConfig(
            robot, terrains=("flat", "uneven", "stairs"), gaits=("trot", "crawl"), frictions=(1.0, 0.2),
            samples=samples, seconds=10.0, seed=seed, out=out,
        )  # fmt: skip
        collect(config, progress=False, log=lambda _: None)
        parts = RolloutDataset(out, head.window, head.signals).split((0.5, 0.5), seed=0)
        (fit_x, fit_contact), (x, contact) = (p.pi_windows(head.bounds(robot), None, 5) for p in parts)
    with torch.inference_mode():
        fit_logits, logits = (
            torch.cat([head.model(torch.from_numpy(t)) for t in np.array_split(a, 32)]) for a in (fit_x, x)
        )
    temperature = fit_temperature(fit_logits, torch.as_tensor(contact_state(fit_contact)))
    errors = calibration_errors(logits, torch.as_tensor(contact_state(contact)), temperature, head.legs)
    legs = head.legs
    rows = {}
    for (label, t), ece in zip((("as bundled (T = 1)", 1.0), (f"temperature {temperature}", temperature)),
                               errors.values(), strict=True):  # fmt: skip
        p = contact_probabilities(logits / t, len(legs)).numpy()
        rows[label] = {**ece, "accuracy": float(((p > 0.5) == contact).mean())}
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--head", default="b2")
    parser.add_argument("--robot", default=None, help="robot (default: the head's first)")
    parser.add_argument("--first-steps", action="store_true", help="measure the first steps after reset")
    parser.add_argument("--calibration", action="store_true", help="measure ECE and temperature scaling")
    parser.add_argument("--samples", type=int, default=20_000, help="fresh steps for --calibration")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the fresh episodes (--calibration)")
    parser.add_argument("--json", action="store_true", help="end with the results as one JSON line")
    args = parser.parse_args()
    results: dict[str, object] = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, no GPU",
        "load_average": os.getloadavg()[0],
    }
    if args.first_steps:
        results["first_steps"] = first_steps(args.head, args.robot)
    if args.calibration:
        results["calibration"] = calibration(args.head, args.robot, args.samples, args.seed)
    if not (args.first_steps or args.calibration):
        results["speed"] = speed(args.head)
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
