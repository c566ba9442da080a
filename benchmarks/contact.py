"""The PI paper's Table II on a rollout dataset: every step scored, over seeds, with the paired PI-Lin gap.

    python benchmarks/contact.py run --protocol table2 --data data/b2-mpc2 --commit   # what is missing
    python benchmarks/contact.py run --protocol table2 --data data/b2-mpc2 --models mlp,grf --gaits trot
    python benchmarks/contact.py report --protocol table2
    python benchmarks/contact.py report --protocol split-study   # beside table2's episode-split cells

The protocols (models, seeds, the paper's recipe, the split, the test steps) are in
:mod:`pi_gym.contact.protocol`. Each cell's model trains in ``--scratch``; its record (metrics on each test
set, training size and time, code provenance) goes to ``--results`` (committed:
``benchmarks/results/contact/<protocol>/``). A stopped run resumes; two processes share a queue (one per
core). Training uses one torch thread per process.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import torch

from pi_gym.contact.protocol import NAMES, PROTOCOLS, Protocol, run_protocol, table
from pi_gym.records import git_commit

RESULTS = Path(__file__).parent / "results" / "contact"
METRICS = {"state_accuracy": "state acc. %", "leg_avg_accuracy": "leg avg. acc. %"}


def _pct(mean: float, low: float, high: float) -> str:
    return f"{100 * mean:.2f} [{100 * low:.2f}, {100 * high:.2f}]"


def report(protocol: Protocol, results: Path) -> None:
    """Print the protocol's table (markdown): per metric, mean [95 % interval] over seeds, and paired gaps."""
    columns = {m: {_key(r): r for r in table(protocol, results, m)} for m in METRICS}
    rows = list(columns["state_accuracy"].values())
    base = {_key(r): r for r in table(PROTOCOLS["table2"], results)} if protocol.split_by != "episode" else {}
    head = ["gait - test", "train", "model", "seeds", *METRICS.values()]
    if base:
        head.append("episode split (table2) state acc. %")
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for r in rows:
        cells = [f"{r['gait']} - {r['test']}", r["train"], NAMES[r["model"]], str(r["seeds"])]
        cells += [_pct(columns[m][_key(r)]["mean"], columns[m][_key(r)]["low"], columns[m][_key(r)]["high"])
                  for m in METRICS]  # fmt: skip
        if base:
            other = base.get(_key(r))
            cells.append(_pct(other["mean"], other["low"], other["high"]) if other else "-")
        print("| " + " | ".join(cells) + " |")
    gaps = [r for r in rows if "diff" in r]
    if gaps:
        print("\nPI ConcatCNN - Lin et al. CNN, state accuracy, paired by seed (points):\n")
        for r in gaps:
            mean, low, high, per_seed = r["diff"]
            seeds = ", ".join(f"{100 * d:+.2f}" for d in per_seed)
            print(f"- {r['gait']} - {r['test']} ({r['train']}): {100 * mean:+.2f} [{100 * low:+.2f}, "
                  f"{100 * high:+.2f}], per seed {seeds}")  # fmt: skip
    steps = "every step" if protocol.test_stride == 1 else f"every {protocol.test_stride} steps"
    print(f"\nmean [95 % bootstrap interval] over seeds; tests score {steps} of the test episodes from step "
          f"{protocol.first}; split by {protocol.split_by}")  # fmt: skip


def _key(row: dict) -> tuple[str, str, str, str]:
    return row["gait"], row["test"], row["train"], row["model"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for command in ("run", "report"):
        p = commands.add_parser(command)
        p.add_argument("--protocol", default="table2", choices=list(PROTOCOLS))
        p.add_argument("--results", type=Path, default=RESULTS)
    run = commands.choices["run"]
    run.add_argument("--data", required=True, help="the dataset directory")
    run.add_argument("--models", type=lambda s: tuple(s.split(",")), default=None, help="comma-separated")
    run.add_argument("--gaits", type=lambda s: tuple(s.split(",")), default=None, help="comma-separated")
    run.add_argument("--scratch", type=Path, default=Path(tempfile.gettempdir()) / "pi_gym_contact")
    run.add_argument("--commit", action="store_true", help="commit each finished cell's record")
    args = parser.parse_args()
    protocol = PROTOCOLS[args.protocol]
    if args.command == "report":
        report(protocol, args.results)
        return
    subset = {k: v for k, v in (("models", args.models), ("gaits", args.gaits)) if v}
    try:
        protocol = dataclasses.replace(protocol, **subset)
    except ValueError as err:
        parser.error(str(err))
    torch.set_num_threads(1)

    def commit(path: Path) -> None:
        git_commit(path, f"results: contact {protocol.name} {path.stem}")

    run_protocol(protocol, args.data, args.results, args.scratch, on_finished=commit if args.commit else None)


if __name__ == "__main__":
    main()
