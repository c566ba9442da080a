"""Table II's protocol: a tiny grid run end to end on real data, resumed, tabled over seeds, paired gaps."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pi_gym.contact.protocol import TEST_SETS, Cell, Protocol, record_path, run_protocol, table
from pi_gym.contact.recipe import TrainConfig
from pi_gym.contact.windows import load_splits
from pi_gym.datasets import CollectConfig, RolloutDataset, collect

ROOT = Path(__file__).resolve().parents[1]

TINY = Protocol(
    "tiny", models=("mlp", "grf", "grf_estimate"), seeds={"mlp": (0, 1)}, gaits=("trot",), first=20, stride=5,
    fused_stride=10, epochs=1,
)  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("table2") / "go1"
    config = CollectConfig(
        "go1", controller="reference", gaits=("trot",), frictions=(1.0, 0.2), seconds=1.0, samples=4000,
        out=str(out),
    )  # fmt: skip
    collect(config, progress=False)
    return out


@pytest.fixture(scope="module")
def ran(data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[dict]]:
    results, scratch = tmp_path_factory.mktemp("results"), tmp_path_factory.mktemp("scratch")
    return results, scratch, run_protocol(TINY, data, results, scratch, log=lambda _: None)


def test_every_cell_is_scored_at_every_test_step_of_its_test_sets(data, ran):
    results, _, records = ran
    assert sorted((r["train"], r["model"], r["seed"]) for r in records) == sorted(
        (t, m, s)
        for t in ("stable", "fused")
        for m, s in (("mlp", 0), ("mlp", 1), ("grf", 0), ("grf_estimate", 0))
    )
    test = load_splits(data, 10, None, ("trot",), TrainConfig.split, TrainConfig.split_seed)["test"]
    steps = {
        f: sum(e.steps - TINY.first for e in test.episodes if e.attrs["friction"] == f) for f in (1.0, 0.2)
    }
    assert min(steps.values()) > 0
    for r in records:
        assert set(r["tests"]) == set(TEST_SETS[r["train"]]) and r["provenance"]["commit"]
        assert record_path(TINY, Cell(r["gait"], r["train"], r["model"], r["seed"]), results).is_file()
        assert r["tests"]["fused"]["samples"] == steps[1.0] + steps[0.2]  # every step from step 20
        if r["train"] == "stable":
            assert (r["tests"]["stable"]["samples"], r["tests"]["slippery"]["samples"]) == (
                steps[1.0],
                steps[0.2],
            )
        assert all(0 < m["state_accuracy"] <= 1 for m in r["tests"].values())


def test_a_rerun_trains_nothing_and_a_lost_record_is_scored_again_from_its_model(data, ran):
    results, scratch, _ = ran
    assert run_protocol(TINY, data, results, scratch, log=lambda _: None) == []
    path = results / "tiny" / "trot-stable-mlp-1.json"
    before = json.loads(path.read_text())
    path.unlink()
    (again,) = run_protocol(TINY, data, results, scratch, log=lambda _: None)
    assert again["tests"] == before["tests"] and again["train_seconds"] == before["train_seconds"]


def test_the_table_gives_the_mean_over_seeds_and_the_paired_gap(ran):
    results, _, records = ran
    rows = table(TINY, results, pair=("mlp", "grf"))
    assert len(rows) == 4 * 3  # (3 tests of stable training + 1 of fused) x 3 models
    mlp = next(r for r in rows if r["model"] == "mlp" and r["test"] == "slippery")
    values = [
        r["tests"]["slippery"]["state_accuracy"]
        for r in records
        if r["model"] == "mlp" and r["train"] == "stable"
    ]
    assert (
        mlp["seeds"] == 2
        and mlp["mean"] == pytest.approx(np.mean(values))
        and mlp["low"] <= mlp["mean"] <= mlp["high"]
    )
    grf = next(r for r in records if r["model"] == "grf" and r["train"] == "stable")
    assert mlp["diff"][3] == pytest.approx([values[0] - grf["tests"]["slippery"]["state_accuracy"]])


def test_the_benchmark_refuses_an_unknown_model(data, tmp_path):
    script = [sys.executable, ROOT / "benchmarks" / "contact.py"]
    wrong = subprocess.run([*script, "run", "--data", data, "--models", "mlp,svm", "--results", tmp_path],
                           capture_output=True, text=True)  # fmt: skip
    assert wrong.returncode == 2 and "unknown model svm; the protocol's models are" in wrong.stderr


def test_bad_protocols_are_one_line_errors():
    with pytest.raises(ValueError, match="unknown training set icy; expected stable, fused"):
        Protocol(train_sets=("icy",))
    with pytest.raises(ValueError, match="split_by 'window' takes learned models only"):
        Protocol(models=("mlp", "grf"), split_by="window")


def test_records_of_another_recipe_are_refused(ran, data):
    results, scratch, _ = ran
    other = dataclasses.replace(TINY, epochs=2)
    with pytest.raises(
        ValueError, match=r"mlp-0.json was made with another protocol \(epochs: 1 there, 2 here\)"
    ):
        run_protocol(other, data, results, scratch, log=lambda _: None)


def test_an_extra_test_set_is_added_to_the_records_without_training_again(ran, data, tmp_path):
    results, scratch, records = ran
    shutil.copytree(results, tmp_path / "results")
    other = tmp_path / "other"
    extra = dataclasses.replace(TINY, extra_tests={"other": str(other)})
    assert run_protocol(extra, data, tmp_path / "results", scratch, log=lambda _: None) == []  # no data yet
    collect(CollectConfig("go1", controller="reference", frictions=(0.2,), seconds=1.0, samples=500, seed=9,
                          out=str(other)), progress=False)  # fmt: skip
    assert run_protocol(extra, data, tmp_path / "none", scratch, train=False, log=lambda _: None) == []
    assert not (tmp_path / "none").exists()  # without records and without training, nothing is written
    completed = run_protocol(extra, data, tmp_path / "results", scratch, train=False, log=lambda _: None)
    steps = sum(e.steps - TINY.first for e in RolloutDataset(other, 10).episodes)
    assert len(completed) == len(records) and all(r["tests"]["other"]["samples"] == steps for r in completed)
    before = {(r["train"], r["model"], r["seed"]): r for r in records}
    for r in completed:  # the other tests, the thresholds and the trained models are those of before
        old = before[(r["train"], r["model"], r["seed"])]
        assert {k: v for k, v in r["tests"].items() if k != "other"} == old["tests"]
        assert r.get("threshold") == old.get("threshold") and r.get("train_seconds") == old.get(
            "train_seconds"
        )
        assert r["provenance"] == old["provenance"] and set(r["added_tests"]) == {"other"}
