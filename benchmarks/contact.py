"""The PI paper's Table II on a rollout dataset: every step scored, over seeds, with the paired PI-Lin gap.

    python benchmarks/contact.py run --protocol table2 --data data/b2-mpc2 --commit   # what is missing
    python benchmarks/contact.py run --protocol table2 --data data/b2-mpc2 --models mlp,grf --gaits trot
    python benchmarks/contact.py run --protocol table2 --data data/b2-mpc2 --no-train   # add a new test set
    python benchmarks/contact.py report --protocol table2
    python benchmarks/contact.py report --protocol split-study   # beside table2's episode-split cells

``data/b2-mpc2`` is collected by the ``pi-gym collect`` command atop docs/results.md's Table II section.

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

from pi_gym.contact.protocol import NAMES, PAPER_TABLE2, PROTOCOLS, Protocol, run_protocol, table
from pi_gym.records import git_commit, interval_text, paired_points

RESULTS = Path(__file__).parent / "results" / "contact"
METRICS = {"state_accuracy": "state acc. %", "leg_avg_accuracy": "leg avg. acc. %"}


def _cell(row: dict | None, wanted: int) -> str:
    """A row's mean [95 % interval] in %, its seed count where it has fewer than ``wanted``; '-' if none."""
    if row is None:
        return "-"
    text = interval_text(*(100 * row[k] for k in ("mean", "low", "high")), seeds=row["seeds"])
    return text + (f" ({row['seeds']} of {wanted})" if row["seeds"] < wanted else "")


def report(protocol: Protocol, results: Path) -> None:
    """Print the protocol's tables (markdown): per metric a row per test, a column per model; the gaps.

    A cell is the mean over seeds and its 95 % bootstrap interval, in %; a split-study protocol gets
    ``table2``'s episode-split cell of the same model beside each of its own, the state accuracy the paper's
    (:data:`~pi_gym.contact.protocol.PAPER_TABLE2`) in its last column.
    """
    steps = "every step" if protocol.test_stride == 1 else f"every {protocol.test_stride} steps"
    beside = protocol.split_by != "episode"
    rows = {m: table(protocol, results, m) for m in METRICS}
    for metric, name in METRICS.items():
        cells = {_key(r): r for r in rows[metric]}
        base = {_key(r): r for r in table(PROTOCOLS["table2"], results, metric)} if beside else {}
        if not cells:
            print(f"no records of {protocol.name} in {results}")
            return
        models = [m for m in protocol.models if any(k[3] == m for k in cells)]
        columns = [(m, None) for m in models] + [(m, base) for m in models if base]
        paper = ["paper: PI CNN / Lin"] if metric == "state_accuracy" else []
        names = [NAMES[m] + (" (episode split, table2)" if other else "") for m, other in columns]
        head = ["gait", "test", "trained on", *names, *paper]
        print(f"\n{name}, mean [95 % bootstrap interval] over seeds:\n")
        print("| " + " | ".join(head) + " |\n|" + "---|" * 3 + "---:|" * (len(head) - 3))
        tests = dict.fromkeys(k[:3] for k in cells)  # in the table's order, the protocol's gaits first
        for gait, test, train in sorted(tests, key=lambda k: protocol.gaits.index(k[0])):
            row = [gait, test, train]
            for model, other in columns:
                found = (other if other is not None else cells).get((gait, test, train, model))
                row.append(_cell(found, len(protocol.model_seeds(model))))
            if paper:
                row.append(" / ".join(f"{v:.2f}" for v in PAPER_TABLE2.get((gait, test, train), ())) or "-")
            print("| " + " | ".join(row) + " |")
    gaps = [r for r in rows["state_accuracy"] if "diff" in r]
    if gaps:
        print("\nPI ConcatCNN - Lin et al. CNN, state accuracy, paired by seed (points):\n")
        for r in gaps:
            mean, low, high, per_seed = r["diff"]
            points = paired_points((100 * mean, 100 * low, 100 * high, [100 * d for d in per_seed]))
            print(f"- {r['gait']} - {r['test']} ({r['train']}): {points}")
    missing = [NAMES[m] for m in protocol.models if not any(k[3] == m for k in _keys(rows))]
    if missing:
        print(
            f"\nNo records yet of {', '.join(missing)} (their columns, and the PI - Lin gap, wait for them)."
        )
    scored = "test episodes" if protocol.split_by == "episode" else "episodes' test windows"
    print(
        f"\nTests score {steps} of the {scored} from step {protocol.first}; split by {protocol.split_by}; "
        "the seeds change the training, the test split stays."
    )


def _keys(rows: dict[str, list[dict]]) -> set[tuple[str, str, str, str]]:
    return {_key(r) for table_rows in rows.values() for r in table_rows}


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
    run.add_argument(
        "--no-train", dest="train", action="store_false",
        help="only add the test sets the records lack (e.g. an extra test collected since); train nothing",
    )  # fmt: skip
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

    run_protocol(
        protocol, args.data, args.results, args.scratch, on_finished=commit if args.commit else None,
        train=args.train,
    )  # fmt: skip


if __name__ == "__main__":
    main()
