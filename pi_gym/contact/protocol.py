"""The PI paper's Table II protocol as a resumable set of cells: every model, gait, training set and seed.

Table II of the paper trains each contact estimator per gait on stable ground (friction 1.0) and tests it on
the stable, slippery (0.2) and fused (both) test episodes, and trains on fused ground and tests on fused. A
:class:`Protocol` fixes that grid on one dataset: the models, each model's seeds, the paper's recipe (40
epochs, learning rate 1e-4, windows ending from step 149 on, which Lin et al.'s 150-step window needs), how
the data are split and at which steps the tests score (every step by default). A *cell* is one model trained
once (a gait, a training set, a seed) and scored on every test set of its training set; its record, a small
JSON file with the metrics, the training's size and time and the code's provenance, is all that is kept (the
weights stay in a scratch folder). :func:`run_protocol` trains the cells without a record, so a stopped
queue resumes and several processes share it (:func:`~pi_gym.records.claim`); :func:`table` gives each
model's mean and 95 % bootstrap interval over seeds per row of the table, and the paired difference of two
models over the seeds both have.

The force thresholds (``grf``: the simulator's contact force, an oracle a robot without foot sensors does not
have; ``grf_estimate``: the force estimated from joint torques and the leg Jacobian) are fitted on the
training windows and have nothing random: one seed.

Example:
    >>> p = Protocol(models=("mlp", "grf"), seeds={"mlp": (0, 1)}, gaits=("trot",))
    >>> [c.name for c in p.cells()][:3]
    ['trot-stable-mlp-0', 'trot-stable-grf-0', 'trot-fused-mlp-0']
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..provenance import differences, provenance
from ..records import claimed, mean_ci, paired, write_atomically
from .baselines import GRFThreshold
from .evaluate import evaluate_model
from .fit import trained_or_reused
from .inputs import ModelInput, model_inputs
from .metrics import contact_metrics
from .models import MODELS
from .recipe import TrainConfig
from .windows import keep_frictions, load_dataset, load_splits

STABLE, SLIPPERY = 1.0, 0.2
"""The frictions of Table II's stable and slippery ground."""

TRAIN_SETS: dict[str, tuple[float, ...] | None] = {"stable": (STABLE,), "fused": None}
"""Training sets by name: the frictions of their episodes (None: every friction)."""

TEST_SETS = {"stable": ("stable", "slippery", "fused"), "fused": ("fused",)}
"""The test sets each training set is scored on."""

TEST_FRICTIONS: dict[str, tuple[float, ...] | None] = {
    "stable": (STABLE,),
    "slippery": (SLIPPERY,),
    "fused": None,
}
"""Test sets by name: the frictions of their episodes."""

FORCE_BASELINES = {"grf": "foot_force", "grf_estimate": "foot_force_estimate"}
"""The force-threshold baselines and the signal each thresholds."""

NAMES = {
    "concat_cnn": "PI ConcatCNN",
    "light_cnn": "PI LightCNN",
    "lin_cnn": "Lin et al. CNN",
    "mlp": "MLP (10 steps)",
    "grf": "force threshold (simulator's force, oracle)",
    "grf_estimate": "force threshold (estimated from joint torques)",
}
"""How the table names each model."""


PAPER_TABLE2: dict[tuple[str, str, str], tuple[float, float]] = {
    ("trot", "stable", "stable"): (99.46, 96.69),
    ("trot", "slippery", "stable"): (88.41, 86.69),
    ("trot", "fused", "stable"): (93.77, 91.45),
    ("trot", "fused", "fused"): (97.73, 93.61),
    ("crawl", "stable", "stable"): (98.85, 96.73),
    ("crawl", "slippery", "stable"): (83.48, 78.48),
    ("crawl", "fused", "stable"): (94.26, 90.24),
    ("crawl", "fused", "fused"): (97.17, 92.79),
}
"""The paper's Table II state accuracy (%) per (gait, test, training set): its PI CNN and Lin et al.'s CNN,
one run each, on its own Mini Cheetah data."""


def _default_seeds() -> dict[str, tuple[int, ...]]:
    cheap, costly = (0, 1, 2, 3, 4), (0, 1)
    return {"concat_cnn": costly, "lin_cnn": costly, "light_cnn": cheap, "mlp": cheap}


@dataclass(frozen=True)
class Cell:
    """One training of the protocol: a model of one gait on one training set with one seed."""

    gait: str
    train: str
    model: str
    seed: int

    @property
    def name(self) -> str:
        """``gait-train-model-seed``: the cell's record is ``<name>.json``."""
        return f"{self.gait}-{self.train}-{self.model}-{self.seed}"


@dataclass(frozen=True)
class Protocol:
    """Table II's grid on one dataset: models, seeds, the recipe, the split and the test steps.

    Args:
        name: The folder of the protocol's records under the results folder.
        models: Learned models (:data:`~pi_gym.contact.models.MODELS`) and force baselines
            (:data:`FORCE_BASELINES`).
        seeds: Seeds per learned model (default: 5 for the cheap models, 2 for ``concat_cnn`` and
            ``lin_cnn``); a force baseline has one.
        gaits: The gaits, one table block each.
        train_sets: Training sets of :data:`TRAIN_SETS`.
        first: Step of each episode at which the first window ends, for training and tests alike.
        stride: Steps between training windows on stable ground.
        fused_stride: Steps between training windows on fused ground (twice the episodes, about as many
            windows).
        test_stride: Steps between scored windows of the test episodes (1: every step).
        epochs, lr: The paper's recipe (with :class:`~pi_gym.contact.recipe.TrainConfig`'s AdamW, batch 64,
            ReduceLROnPlateau and the best validation checkpoint).
        split_by: ``"episode"`` (no episode in two splits) or ``"window"`` (windows split at random, so
            neighbouring windows of one episode fall in train and test: the leak the split study measures).
        extra_tests: Further test sets by name: a dataset directory (relative to where the protocol runs)
            whose every episode of the cell's gait is tested, e.g. another collection on slippery ground;
            one not collected yet is left out, and added to the records once it exists.

    Example:
        >>> Protocol(models=("mlp", "svm"))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: unknown model svm; the protocol's models are concat_cnn, ..., grf, grf_estimate
    """

    name: str = "table2"
    models: tuple[str, ...] = ("concat_cnn", "light_cnn", "lin_cnn", "mlp", "grf", "grf_estimate")
    seeds: Mapping[str, tuple[int, ...]] = field(default_factory=_default_seeds)
    gaits: tuple[str, ...] = ("trot", "crawl")
    train_sets: tuple[str, ...] = ("stable", "fused")
    first: int = 149
    stride: int = 10
    fused_stride: int = 20
    test_stride: int = 1
    epochs: int = 40
    lr: float = 1e-4
    split_by: str = "episode"
    extra_tests: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        known = [*MODELS, *FORCE_BASELINES]
        unknown = [m for m in self.models if m not in known]
        if unknown:
            raise ValueError(
                f"unknown model {', '.join(unknown)}; the protocol's models are {', '.join(known)}"
            )
        unknown = [t for t in self.train_sets if t not in TRAIN_SETS]
        if unknown:
            raise ValueError(f"unknown training set {', '.join(unknown)}; expected {', '.join(TRAIN_SETS)}")
        forces = [m for m in self.models if m in FORCE_BASELINES]
        if self.split_by != "episode" and forces:
            raise ValueError(
                f"the force baselines ({', '.join(forces)}) are fitted on episodes; split_by "
                f"{self.split_by!r} takes learned models only"
            )

    def test_sets(self, train: str) -> tuple[str, ...]:
        """The test sets of a cell trained on ``train``: Table II's, then the extra ones whose data exist."""
        return (*TEST_SETS[train], *(name for name, path in self.extra_tests.items() if Path(path).is_dir()))

    def model_seeds(self, model: str) -> tuple[int, ...]:
        """The seeds of ``model``: one for a force baseline."""
        return (0,) if model in FORCE_BASELINES else tuple(self.seeds.get(model, (0,)))

    def cells(self) -> list[Cell]:
        """Every cell, seed-major: each model's first seed, then the second, ...

        A queue stopped half-way leaves comparable models.
        """
        depth = max(len(self.model_seeds(m)) for m in self.models)
        return [
            Cell(gait, train, model, seeds[i])
            for i in range(depth)
            for gait in self.gaits
            for train in self.train_sets
            for model in self.models
            if i < len(seeds := self.model_seeds(model))
        ]

    def train_config(self, cell: Cell, data: str | Path) -> TrainConfig:
        """The :class:`~pi_gym.contact.recipe.TrainConfig` of a learned model's cell."""
        return TrainConfig(
            data=(str(data),), model=cell.model, gaits=(cell.gait,), frictions=TRAIN_SETS[cell.train],
            first=self.first, stride=self.fused_stride if cell.train == "fused" else self.stride,
            eval_stride=self.test_stride, epochs=self.epochs, lr=self.lr, seed=cell.seed, name=cell.name,
            split_by=self.split_by,
        )  # fmt: skip


def run_cell(
    protocol: Protocol,
    cell: Cell,
    data: str | Path,
    scratch: Path,
    record: dict[str, Any] | None = None,
    log: Callable[[str], Any] = print,
) -> dict[str, Any]:
    """Train one cell (or fit its threshold) and score it on each of its test sets; return its record.

    Given the cell's ``record``, only the test sets it lacks are scored (its threshold, or its model in
    ``scratch``, is reused; a model no longer there is trained again); the record's ``provenance`` stays that
    of the code that trained the cell, and ``added_tests`` names the code that scored each later test.
    """
    start = time.perf_counter()
    record = dict(record or {**dataclasses.asdict(cell), "data": str(data), "tests": {}})
    tests = dict(record["tests"])
    wanted = [t for t in protocol.test_sets(cell.train) if t not in tests]
    if cell.model in FORCE_BASELINES:
        kind = ModelInput(FORCE_BASELINES[cell.model])
        parts = load_splits(data, 10, (kind.value,), (cell.gait,), TrainConfig.split, TrainConfig.split_seed)
        if "threshold" not in record:
            stride = protocol.fused_stride if cell.train == "fused" else protocol.stride
            train = keep_frictions(parts["train"], TRAIN_SETS[cell.train])
            forces, states = model_inputs(kind, train, None, protocol.first, stride)
            record.update(threshold=GRFThreshold().fit(forces, states).threshold, train_windows=len(states))
        model = GRFThreshold(record["threshold"])
        for test in wanted:
            if test in protocol.extra_tests:
                part = load_dataset(protocol.extra_tests[test], 10, (kind.value,), (cell.gait,))
            else:
                part = keep_frictions(parts["test"], TEST_FRICTIONS[test])
            forces, states = model_inputs(kind, part, None, protocol.first, protocol.test_stride)
            tests[test] = contact_metrics(model.predict(forces), states)
    else:
        out = scratch / cell.name  # a model left there by a training of another config is refused
        run = trained_or_reused(protocol.train_config(cell, data), out, log).training
        record.update(train_windows=run.train_windows, epochs_run=run.epochs_run, train_seconds=run.seconds)
        for test in wanted:
            extra = protocol.extra_tests.get(test)
            tests[test] = evaluate_model(
                out, extra or data, "all" if extra else "test", None if extra else TEST_FRICTIONS[test],
                stride=protocol.test_stride, log=log,
            )  # fmt: skip
    if "provenance" in record:  # the code that trained the cell stays named; each added test names its own
        record["added_tests"] = {**record.get("added_tests", {}), **dict.fromkeys(wanted, provenance())}
    else:
        record["provenance"] = provenance()
    record.update(tests=tests, protocol=dataclasses.asdict(protocol))
    record["seconds"] = record.get("seconds", 0.0) + time.perf_counter() - start
    return record


def record_path(protocol: Protocol, cell: Cell, results: Path) -> Path:
    """Where the record of ``cell`` lives."""
    return results / protocol.name / f"{cell.name}.json"


GRID = ("name", "models", "seeds", "gaits", "train_sets", "extra_tests")
"""The fields of a :class:`Protocol` that choose cells; the others (the recipe, split and test steps) are the
same for every record of a protocol (extra tests are added to the records that lack them)."""


def _read_record(protocol: Protocol, path: Path) -> dict[str, Any]:
    """The record at ``path``; a one-line error if another recipe, split or test stride made it."""
    record = json.loads(path.read_text())
    ours = {k: v for k, v in dataclasses.asdict(protocol).items() if k not in GRID}
    theirs = {k: v for k, v in record["protocol"].items() if k not in GRID}
    if ours != theirs:
        changed = differences(theirs, ours)
        raise ValueError(f"{path} was made with another protocol ({changed}); move it away to run it again")
    return record


def run_protocol(
    protocol: Protocol,
    data: str | Path,
    results: Path,
    scratch: Path,
    on_finished: Callable[[Path], Any] | None = None,
    log: Callable[[str], Any] = print,
    train: bool = True,
) -> list[dict[str, Any]]:
    """Run the cells of ``protocol`` that have no record in ``results``; return the new records.

    A record that lacks a test set (an extra test added since) is completed; with ``train=False`` that is
    all that runs (the cells without a record wait for a run that trains). A record is written once its
    cell is scored (``on_finished`` gets its path, e.g. to commit it); a model
    trained before a stop is found in ``scratch`` and only scored again. Cells held by another live process
    are skipped.
    """
    done = []
    for cell in protocol.cells():
        path = record_path(protocol, cell, results)
        found = _read_record(protocol, path) if path.is_file() else None
        complete = found is not None and set(found["tests"]) >= set(protocol.test_sets(cell.train))
        if complete or (found is None and not train):
            continue
        work = scratch / protocol.name / cell.name
        with claimed(work) as mine:
            again = _read_record(protocol, path) if path.is_file() else None  # done meanwhile?
            if not mine or (again is not None and set(again["tests"]) >= set(protocol.test_sets(cell.train))):
                log(f"{cell.name}: another process runs it, or ran it")
                continue
            record = run_cell(protocol, cell, data, scratch / protocol.name, again, log=log)
            write_atomically(path, json.dumps(record, indent=1))  # before the claim ends
        accuracy = ", ".join(f"{t} {100 * m['state_accuracy']:.2f} %" for t, m in record["tests"].items())
        log(f"{cell.name}: {accuracy}")
        if on_finished is not None:
            on_finished(path)
        done.append(record)
    return done


def load_records(protocol: Protocol, results: Path) -> list[dict[str, Any]]:
    """The records of the protocol's cells found in ``results`` (refused if another recipe made them)."""
    paths = (record_path(protocol, cell, results) for cell in protocol.cells())
    return [_read_record(protocol, p) for p in paths if p.is_file()]


def table(
    protocol: Protocol,
    results: Path,
    metric: str = "state_accuracy",
    pair: tuple[str, str] = ("concat_cnn", "lin_cnn"),
) -> list[dict[str, Any]]:
    """One row per gait, test set, training set and model with records: ``metric`` over seeds.

    A row: ``gait``, ``test``, ``train``, ``model``, ``seeds`` (their number), ``mean, low, high`` (the mean
    over seeds and its 95 % bootstrap interval), ``values`` (per seed) and, on the rows of ``pair[0]``,
    ``diff`` (``pair[0] - pair[1]`` seed by seed over the seeds both have: ``(mean, low, high, per_seed)``).
    """
    found: dict[tuple[str, str, str, str], dict[int, float]] = {}
    for r in load_records(protocol, results):
        for test, metrics in r["tests"].items():
            found.setdefault((r["gait"], test, r["train"], r["model"]), {})[r["seed"]] = metrics[metric]
    rows = []
    order = {"stable": 0, "slippery": 1, "fused": 2}
    for (gait, test, train, model), values in sorted(
        found.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 3), kv[0][2] != "stable", kv[0][3])
    ):
        mean, low, high = mean_ci(list(values.values()))
        row: dict[str, Any] = {
            "gait": gait, "test": test, "train": train, "model": model, "seeds": len(values),
            "mean": mean, "low": low, "high": high, "values": values,
        }  # fmt: skip
        other = found.get((gait, test, train, pair[1])) if model == pair[0] else None
        if other and (diff := paired(values, other)):
            row["diff"] = diff
        rows.append(row)
    return rows


PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol(extra_tests={"slipping": "data/b2-mpc-mu025"}),
        Protocol(
            "split-study", models=("light_cnn", "mlp"), train_sets=("stable",), split_by="window",
            seeds={"light_cnn": (0, 1, 2, 3, 4), "mlp": (0, 1, 2, 3, 4)},
        ),
    )
}  # fmt: skip
"""The protocols by name: ``table2`` (the paper's Table II, episodes split) and ``split-study`` (the cheap
models trained and tested on windows split at random, to set beside ``table2``'s same cells). ``table2``'s
extra test ``slipping`` is every episode of ``data/b2-mpc-mu025``: the MPC planning with a fixed friction of
0.25 on 0.2 ground (its estimate off), 31-55 % of stance samples slipping, two in three episodes falling."""
