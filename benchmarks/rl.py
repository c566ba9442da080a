"""PPO on raw, proprioceptive, history and PI observations: training, baselines, tables and learning curves.

    python benchmarks/rl.py run --set ant --commit        # train what is missing; commit each finished run
    python benchmarks/rl.py report --set b2-history      # the table, and the curves as a PNG
    python benchmarks/rl.py throughput --set b2-history  # steps/s of every mode's configuration

The sets (env, modes, seeds, the one PPO configuration, the baselines) are in :mod:`pi_gym.policies.sets`;
the harness in :mod:`pi_gym.policies.benchmark`. Each run trains in ``--scratch`` (checkpoints, resume
points) and its small results go to ``--results`` (committed: ``benchmarks/results/rl/<set>/``). Runs are
resumed after a stop; two processes given the same set share its queue (start one per core). Training uses
one thread per process.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import torch

from pi_gym.policies.benchmark import load_runs, plot_curves, run_set, table, throughput
from pi_gym.policies.sets import SETS
from pi_gym.records import git_commit, interval_text, mean_ci

RESULTS = Path(__file__).parent / "results" / "rl"


def _cell(value: tuple[float, ...] | None, digits: int, seeds: int) -> str:
    """A mean with its interval; one seed's value alone (it has no interval); a difference's seed count."""
    if value is None:
        return "-"
    if len(value) > 3:  # a paired difference: over the seeds both modes have
        seeds = len(value[3])
    return interval_text(*value[:3], seeds, digits) + (f" ({seeds})" if len(value) > 3 else "")


def _commits(bset_name: str, results: Path) -> str:
    """Which code made the set's records: each commit and its runs (baselines too), and any changed tree."""
    by_commit: dict[str, list[str]] = {}
    for path in sorted((results / bset_name).glob("*/run.json")):
        for segment in json.loads(path.read_text())["segments"]:
            name = path.parent.name + (" (changed tree)" if segment["dirty"] else "")
            by_commit.setdefault((segment["commit"] or "unknown")[:7], []).append(name)
    for path in sorted((results / bset_name / "baselines").glob("*.json")):
        provenance = json.loads(path.read_text())["provenance"]
        by_commit.setdefault((provenance["commit"] or "unknown")[:7], []).append(path.stem + " (baseline)")
    return "; ".join(f"{commit}: {', '.join(sorted(set(names)))}" for commit, names in by_commit.items())


def report(name: str, results: Path, plot: Path) -> None:
    """Print the set's table (markdown) and write its learning curves to ``plot``."""
    bset = SETS[name]
    rows = table(bset, results)
    digits = {"return": 0, "fell": 2, "tracking_error": 3, "yaw_error": 3, "length": 0}
    metrics = bset.metrics
    head = [
        "mode",
        "seeds",
        "parameters",
        *metrics,
        *(f"{m} - {bset.reference}" for m in metrics[:2]),
        "min/run",
    ]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in rows:
        seeds = row["seeds"] or 2  # a baseline: its interval over episodes
        cells = [
            f"`{row['mode']}`" if row["seeds"] else f"{row['mode']} (baseline)",
            str(row["seeds"] or "-"),
        ]
        cells.append(f"{row['parameters']:,}" if "parameters" in row else "-")
        cells += [_cell(row.get(m), digits.get(m, 3), seeds) for m in metrics]
        cells += [_cell(row.get(f"{m}_diff"), digits.get(m, 3), seeds) for m in metrics[:2]]
        cells.append(f"{row['minutes']:.0f}" if "minutes" in row else "-")
        print("| " + " | ".join(cells) + " |")
    plot_curves(bset, results, plot)
    print(
        "\nmean [95 % bootstrap interval] over seeds (baselines: over episodes; one seed: its value; with 2 "
        "or 3 seeds the interval is about their range); differences paired by seed, (n) the seeds both have; "
        f"curves: {plot}\ncode: {_commits(name, results)}"
    )
    runs = load_runs(bset, results).get(bset.reference, [])
    if bset.anchor is not None and runs:
        what, mean, spread = bset.anchor
        values = [r["final"][metrics[0]] for r in runs]
        _, low, high = mean_ci(values)
        seeds = ", ".join(f"{v:,.0f}" for v in values)
        within = sum(abs(v - mean) <= spread for v in values)
        above = sum(v > mean + spread for v in values)
        print(
            f"anchor: {what} {mean:,.0f} +- {spread:,.0f} (one run, spread over episodes); "
            f"`{bset.reference}` per seed {seeds}: {within} of {len(values)} within it, {above} above, "
            f"{len(values) - within - above} below; the anchor is "
            f"{'inside' if low <= mean <= high else 'outside'} the seeds' 95 % bootstrap interval "
            f"[{low:,.0f}, {high:,.0f}] (over {len(values)} seeds)"
        )


def print_throughput(name: str, modes: list[str], steps: int) -> None:
    """Train each mode's configuration for ``steps`` steps (no evaluation); print steps/s and min per 1 M."""
    torch.set_num_threads(1)
    for mode in modes:
        start = time.perf_counter()
        rates = throughput(dataclasses.replace(SETS[name].config(mode, 0), timesteps=steps))
        print(
            f"{name} {mode}: {rates['wall']:.0f} steps/s, {1e6 / rates['wall'] / 60:.0f} min per 1 M steps "
            f"({rates['parameters']:,} parameters, {time.perf_counter() - start:.0f} s in all)",
            flush=True,
        )


def _seeds(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds are comma-separated integers, got {text!r}") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for command in ("run", "report", "throughput"):
        p = commands.add_parser(command)
        p.add_argument("--set", required=True, choices=list(SETS), dest="name")
        if command != "throughput":
            p.add_argument("--results", type=Path, default=RESULTS)
        if command != "report":
            p.add_argument("--modes", type=lambda s: s.split(","), default=None, help="comma-separated")
    run = commands.choices["run"]
    run.add_argument("--seeds", type=_seeds, default=None, help="comma-separated, of the set's seeds")
    run.add_argument("--scratch", type=Path, default=Path(tempfile.gettempdir()) / "pi_gym_rl")
    run.add_argument("--commit", action="store_true", help="commit each finished run's results folder")
    run.add_argument("--allow-new-commit", action="store_true", help="resume runs that other code started")
    commands.choices["report"].add_argument("--plot", type=Path, default=None)
    commands.choices["throughput"].add_argument("--steps", type=int, default=8192)
    args = parser.parse_args()
    bset = SETS[args.name]
    try:
        modes = bset.check_modes(args.modes) if getattr(args, "modes", None) else list(bset.modes)
    except ValueError as err:
        parser.error(str(err))
    others = sorted(set(getattr(args, "seeds", None) or ()) - set(bset.seeds))
    if others:
        parser.error(f"set {args.name!r} has seeds {list(bset.seeds)}, not {others}")
    if args.command == "run":
        torch.set_num_threads(1)

        def commit(folder: Path) -> None:
            git_commit(folder, f"results: rl {args.name} {folder.name}")

        run_set(
            bset, args.results, args.scratch, modes, args.seeds, args.allow_new_commit,
            on_finished=commit if args.commit else None,
        )  # fmt: skip
    elif args.command == "report":
        report(args.name, args.results, args.plot or args.results / args.name / "curves.png")
    else:
        print_throughput(args.name, modes, args.steps)


if __name__ == "__main__":
    main()
