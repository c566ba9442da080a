"""The ``pi-gym`` command."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym

from .adapters import step_seconds
from .registration import PI_IDS, make
from .signals import DEFAULT_SIGNALS, SIGNALS

OBS_CHOICES = ("raw", "proprio", "proprio-stack", "pi", "pi+contact")
"""``train --obs``: the keys of ``pi_gym.policies.train.OBS_MODES`` (here, so ``--help`` needs no torch)."""


def _signals(text: str) -> tuple[str, ...]:
    return tuple(SIGNALS) if text == "all" else tuple(s.strip() for s in text.split(",") if s.strip())


def view(args: argparse.Namespace) -> None:
    """Render the PIs of a random-action rollout to a PNG or GIF."""
    env = (
        gym.make(args.env_id, window=args.window)
        if args.env_id in PI_IDS
        else make(args.env_id, window=args.window, signals=args.signals)
    )
    layout = env.get_wrapper_attr("layout")
    env.action_space.seed(args.seed)
    obs, _ = env.reset(seed=args.seed)
    observations = [obs]
    for _ in range(args.steps - 1):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        if terminated or truncated:
            break
    from .viz import save_rollout

    path = save_rollout(observations, layout, args.out, dt=step_seconds(env), rows=args.rows, fps=args.fps)
    env.close()
    print(f"wrote {path} ({len(observations)} steps of {args.env_id})")


def calibrate_cmd(args: argparse.Namespace) -> None:
    """Calibrate global bounds on a random-action rollout and save them as JSON."""
    from .bounds import calibrate

    env = gym.make(args.env_id)
    bounds = calibrate(env, args.steps, args.signals, seed=args.seed)
    bounds.meta["command"] = " ".join(["pi-gym", *args.argv])
    bounds.save(args.out)
    print(f"wrote {args.out}: {', '.join(bounds.values)} from {args.steps} steps of {args.env_id}")


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def collect_cmd(args: argparse.Namespace) -> None:
    """Collect a rollout dataset with the reference gaits."""
    from .contact.collect import CollectConfig, collect
    from .contact.data import RolloutDataset, statistics

    config = CollectConfig(
        args.robot,
        args.terrain,
        args.gait,
        args.friction,
        args.samples,
        args.out,
        args.episodes_per_shard,
        args.seconds,
        noise={} if args.no_noise else CollectConfig.__dataclass_fields__["noise"].default_factory(),
        seed=args.seed,
    )
    summary = collect(config, workers=args.workers, ray_address=args.ray_address)
    print(
        f"{args.out}: {summary['samples']} samples in {summary['shards']} shards "
        f"({summary['resumed']} resumed)"
    )
    _print_stats(statistics(RolloutDataset(args.out)))


def stats_cmd(args: argparse.Namespace) -> None:
    """Print the contact statistics of a rollout dataset."""
    from .contact.data import RolloutDataset, statistics

    _print_stats(statistics(RolloutDataset(args.data, skip_corrupt=True)))


def _print_stats(rows: list[dict]) -> None:
    print(
        "| gait | friction | episodes | falls | steps | duty factor LF RF LH RH | mean duty | slip fraction |"
    )
    print("|---|---:|---:|---:|---:|---|---:|---:|")
    for r in rows:
        duty = " ".join(f"{v:.2f}" for v in r["duty_factor"])
        print(
            f"| {r['gait']} | {r['friction']} | {r['episodes']} | {r['falls']} | {r['steps']} | {duty} | "
            f"{r['duty_factor_mean']:.2f} | {r['slip_fraction']:.1%} |"
        )


def train_contact_cmd(args: argparse.Namespace) -> None:
    """Train a contact classifier on rollout datasets."""
    import torch

    from .contact.train import TrainConfig, train_contact

    if args.threads:
        torch.set_num_threads(args.threads)
    config = TrainConfig(
        data=args.data,
        model=args.model,
        window=args.window,
        signals=args.signals,
        gaits=args.gait,
        frictions=args.friction,
        split_seed=args.split_seed,
        first=args.first,
        stride=args.stride,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        name=args.name or Path(args.out).name,
    )
    card = train_contact(config, args.out, progress=not args.no_progress)
    print(json.dumps(card["metrics"]["test"]))


def eval_contact_cmd(args: argparse.Namespace) -> None:
    """Evaluate a saved contact model; the last line is the metrics as JSON with --json."""
    from .contact.train import evaluate_model

    metrics = evaluate_model(
        args.model, args.data, args.split, args.friction, args.gait, log=lambda m: print(m, file=sys.stderr)
    )
    if args.json:
        print(json.dumps(metrics))
        return
    legs = " ".join(f"{leg} {v:.4f}" for leg, v in metrics["leg_accuracy"].items())
    f1 = " ".join(f"{leg} {v:.4f}" for leg, v in metrics["foot_f1"].items())
    print(
        f"{metrics['samples']} windows: state accuracy {metrics['state_accuracy']:.4f}, state macro F1 "
        f"{metrics['state_macro_f1']:.4f}\nleg accuracy {legs} (mean {metrics['leg_avg_accuracy']:.4f})\n"
        f"foot F1 {f1} (mean {metrics['foot_f1_mean']:.4f})"
    )


def train_cmd(args: argparse.Namespace) -> None:
    """Train an SB3 agent on raw, stacked or PI observations."""
    from .policies.train import RunConfig, train

    config = RunConfig(
        env_id=args.env, algo=args.algo, obs=args.obs, timesteps=args.timesteps, seed=args.seed,
        n_envs=args.n_envs, window=args.window, env_kwargs=json.loads(args.env_kwargs),
        contact_head=args.contact_head, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq, algo_kwargs=json.loads(args.algo_kwargs),
    )  # fmt: skip
    record = train(config, args.out, progress=not args.no_progress)
    print(
        f"{args.out}: {record['trained_steps']} steps, {record['steps_per_second']:.0f} steps/s, return "
        f"{record['final']['mean_return']:.1f} +- {record['final']['std_return']:.1f}"
    )


def evaluate_cmd(args: argparse.Namespace) -> None:
    """Evaluate a saved run; the last line is the result as JSON."""
    from .policies.train import evaluate

    print(json.dumps(evaluate(args.run_dir, args.episodes, not args.stochastic, not args.no_progress)))


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``pi-gym``."""
    parser = argparse.ArgumentParser(prog="pi-gym", description="Proprioceptive Images for legged-robot RL.")
    commands = parser.add_subparsers(dest="command", required=True)

    p = commands.add_parser("view", help="render the PIs of a rollout (random actions) to a PNG or GIF")
    p.add_argument("env_id", help="a Gymnasium id (e.g. Ant-v5) or a pi_gym/PI-* id")
    p.add_argument("--steps", type=int, default=60, help="rollout length")
    p.add_argument("--out", required=True, help="output file, *.png or *.gif")
    p.add_argument("--window", type=int, default=10)
    p.add_argument("--signals", type=_signals, default=DEFAULT_SIGNALS, help="comma-separated, or 'all'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rows", type=int, default=4, help="moments shown in a PNG")
    p.add_argument("--fps", type=int, default=10, help="frames per second of a GIF")
    p.set_defaults(run=view)

    p = commands.add_parser("calibrate", help="global bounds from a random-action rollout, saved as JSON")
    p.add_argument("env_id")
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--signals", type=_signals, default=tuple(SIGNALS), help="comma-separated, or 'all'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.set_defaults(run=calibrate_cmd)

    p = commands.add_parser(
        "collect", help="collect a rollout dataset (HDF5 shards) with the reference gaits"
    )
    p.add_argument("--robot", required=True)
    p.add_argument("--terrain", type=_names, default=("flat",), help="comma-separated: flat,uneven,stairs")
    p.add_argument("--gait", type=_names, default=("trot",), help="comma-separated: trot,crawl")
    p.add_argument("--friction", type=_floats, default=(1.0,), help="comma-separated friction coefficients")
    p.add_argument("--samples", type=int, required=True, help="steps to collect at least")
    p.add_argument("--out", required=True, help="output directory (rerun to resume)")
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--ray-address", default=None, help="run the shards on a Ray cluster (pi-gym[ray])")
    p.add_argument("--episodes-per-shard", type=int, default=10)
    p.add_argument("--seconds", type=float, default=20.0, help="episode length")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-noise", action="store_true", help="no sensor noise")
    p.set_defaults(run=collect_cmd)

    p = commands.add_parser("stats", help="contact statistics of a rollout dataset")
    p.add_argument("data", help="dataset directory")
    p.set_defaults(run=stats_cmd)

    p = commands.add_parser("train-contact", help="train a contact classifier (the paper's recipe)")
    p.add_argument("--data", type=_names, required=True, help="dataset directories, comma-separated")
    p.add_argument("--out", required=True, help="output directory: weights, card, metrics.csv, tensorboard/")
    p.add_argument("--model", default="concat_cnn", choices=["concat_cnn", "lin_cnn", "mlp"])
    p.add_argument("--window", type=int, default=None, help="default: 10 (concat_cnn, mlp), 150 (lin_cnn)")
    p.add_argument("--signals", type=_signals, default=DEFAULT_SIGNALS)
    p.add_argument("--gait", type=_names, default=None, help="keep only these gaits")
    p.add_argument("--friction", type=_floats, default=None, help="train on these frictions only")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--stride", type=int, default=1, help="steps between training windows")
    p.add_argument("--first", type=int, default=None, help="step at which an episode's first window ends")
    p.add_argument("--split-seed", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--name", default=None, help="name in the model card (default: the --out folder)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=train_contact_cmd)

    p = commands.add_parser("eval-contact", help="contact metrics of a saved model on a dataset")
    p.add_argument("--model", required=True, help="a bundled head's name or a train-contact directory")
    p.add_argument("--data", required=True, help="dataset directory")
    p.add_argument("--split", default="test", choices=["all", "train", "val", "test"])
    p.add_argument("--gait", type=_names, default=None, help="default: the model's training gaits")
    p.add_argument("--friction", type=_floats, default=None)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON line")
    p.set_defaults(run=eval_contact_cmd)

    p = commands.add_parser("train", help="train a PPO or SAC agent on raw, stacked or PI observations")
    p.add_argument("--env", required=True, help="a Gymnasium id, e.g. Ant-v5 or pi_gym/B2-v0")
    p.add_argument("--algo", default="ppo", choices=["ppo", "sac"])
    p.add_argument("--obs", default="pi", choices=OBS_CHOICES, help="what the agent sees (docs/policies.md)")
    p.add_argument("--timesteps", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--n-envs", type=int, default=4)
    p.add_argument("--window", type=int, default=10, help="PI window, and steps of --obs proprio-stack")
    p.add_argument("--env-kwargs", default="{}", help="JSON keyword arguments of gym.make")
    p.add_argument("--algo-kwargs", default="{}", help="JSON keyword arguments of the SB3 algorithm")
    p.add_argument("--contact-head", default="b2", help="head used by --obs pi+contact")
    p.add_argument("--eval-freq", type=int, default=20_000, help="environment steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--checkpoint-freq", type=int, default=100_000)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=train_cmd)

    p = commands.add_parser("evaluate", help="returns of a saved run's agent")
    p.add_argument("run_dir", metavar="RUN", help="run directory written by pi-gym train")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=evaluate_cmd)

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    if getattr(args, "steps", 1) < 1:
        parser.error(f"--steps must be positive, got {args.steps}")
    args.run(args)


if __name__ == "__main__":
    main()
