"""The example and the benchmark script run as a user runs them and produce what they promise."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pi_gym import Bounds
from pi_gym.envs.locomotion import DYNAMICS
from pi_gym.policies.sets import B2_HISTORY_ENV

ROOT = Path(__file__).resolve().parents[1]


def test_encode_signals_example_writes_pngs(tmp_path):
    subprocess.run([sys.executable, ROOT / "examples" / "encode_signals.py", "--out", tmp_path], check=True)
    for name in ("pi_trot.png", "pi_components.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_encoder_benchmark_prints_json_summary():
    result = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "encoder.py", "--json", "--seconds", "0.03"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(summary["us_per_image"]) == {"1", "8", "64", "256"}
    assert all(v > 0 for v in summary["us_per_image"].values())
    assert summary["us_full_obs_batch1"] > 0 and summary["ratio_vs_naive_64"] > 1
    assert "| 64 |" in result.stdout


def test_wrap_env_example_writes_only_into_its_out_folder(tmp_path):
    script, out, cwd = ROOT / "examples" / "wrap_env.py", tmp_path / "out", tmp_path / "cwd"
    cwd.mkdir()
    subprocess.run(
        [sys.executable, script, "--steps", "5", "--out", out], check=True, cwd=cwd, capture_output=True
    )
    assert (out / "wrapped_env.png").stat().st_size > 10_000
    assert Bounds.load(out / "bounds.json").values  # the bounds the wrapper used
    assert not any(cwd.iterdir())


def test_examples_write_into_a_scratch_folder_by_default(tmp_path):
    subprocess.run([sys.executable, ROOT / "examples" / "encode_signals.py"], check=True, cwd=tmp_path)
    assert sorted(p.name for p in (tmp_path / "runs" / "examples").iterdir()) == [
        "pi_components.png",
        "pi_trot.png",
    ]


def test_trot_example_writes_its_pictures(tmp_path):
    script = ROOT / "examples" / "trot.py"
    subprocess.run(
        [sys.executable, script, "--seconds", "0.4", "--out", tmp_path], check=True, capture_output=True
    )
    assert (
        tmp_path / "b2_trot_mpc_contacts.png"
    ).stat().st_size > 10_000  # the GIF needs OpenGL, the plot does not


@pytest.mark.parametrize(("robot", "head"), [(None, None), ("mini_cheetah", "quadrupeds-mlp")])
def test_contact_head_example_plots_the_estimate(tmp_path, robot, head):
    script = ROOT / "examples" / "contact_head.py"
    other = ["--robot", robot, "--head", head] if robot else []  # default: b2 and its head
    result = subprocess.run(
        [sys.executable, script, "--seconds", "0.6", "--out", tmp_path, *other], check=True,
        capture_output=True, text=True,
    )  # fmt: skip
    assert "per-foot accuracy" in result.stdout
    assert (tmp_path / f"{robot or 'b2'}_contact_head.png").stat().st_size > 10_000


def test_contact_errors_benchmark_places_every_wrong_foot(tmp_path):
    from pi_gym.datasets import CollectConfig, collect

    data = tmp_path / "go1"
    collect(CollectConfig("go1", gaits=("trot",), frictions=(0.2,), samples=2000, seconds=4.0,
                          controller="reference", out=str(data)), progress=False)  # fmt: skip
    result = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "contact_errors.py", "--models", "quadrupeds,quadrupeds-mlp",
         "--data", data, "--stride", "3"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    feet = 4 * summary["samples"]
    assert summary["samples"] > 0 and sum(summary["feet"].values()) == feet
    for model in summary["models"].values():  # a PI head and a raw-window head, on the same steps
        wrong = sum(model["wrong_feet"].values())
        assert model["foot_accuracy"] == pytest.approx(1 - wrong / feet)
        assert model["foot_accuracy_within_1_step"] >= model["foot_accuracy"] >= model["state_accuracy"]
        assert all(model["wrong_feet"][p] <= summary["feet"][p] for p in summary["feet"])
    assert summary["feet"]["in stance, sliding"] > 0  # trotting on friction 0.2


def test_train_ppo_example_trains_saves_and_evaluates(tmp_path):
    script = ROOT / "examples" / "train_ppo_pi.py"
    command = [sys.executable, script, "--timesteps", "64", "--n-steps", "16", "--eval-episodes", "1",
               "--env", "pi_gym/Go1-v0", "--out", tmp_path / "ppo.zip"]  # fmt: skip
    result = subprocess.run(command, check=True, capture_output=True, text=True, cwd=tmp_path)
    assert "mean return" in result.stdout and (tmp_path / "ppo.zip").exists()


def test_ci_runs_the_readme_quickstart_as_written():
    readme = (ROOT / "README.md").read_text()
    block = readme[readme.index("## Quickstart") :].split("```bash\n", 1)[1].split("```", 1)[0]
    result = subprocess.run(
        ["bash", ROOT / ".ci" / "run", "--print-quickstart"], check=True, capture_output=True, text=True
    )
    assert result.stdout == block and block.count("\n") == 2
    assert block.startswith("pip install torch==") and block.endswith("\npytest\n")  # CPU torch pinned first


@pytest.mark.parametrize("name", ["ant", "b2-history"])
def test_rl_benchmark_reports_the_committed_runs(tmp_path, name):
    plot = tmp_path / "curves.png"
    result = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "rl.py", "report", "--set", name, "--plot", plot],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    folder = ROOT / "benchmarks" / "results" / "rl" / name
    modes = {p.parent.name.rsplit("-", 1)[0] for p in folder.glob("*/run.json")}
    baselines = {p.stem for p in folder.glob("baselines/*.json")}
    rows = result.stdout.split("\n\n")[0].splitlines()
    assert len(rows) == 2 + len(modes) + len(baselines)  # header, rule, one row per mode and baseline
    assert all(f"| `{mode}` |" in result.stdout for mode in modes)
    assert all(f"| {b} (baseline) |" in result.stdout for b in baselines)
    if name == "ant" and "raw" in modes:  # the anchor the raw runs must reproduce, and whether they do
        anchor = r"anchor: rl-zoo PPO, Ant-v3, 1 M steps 1,327 \+- 452 .*: \d of \d within it, \d above"
        assert re.search(anchor, result.stdout)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sample_rate_benchmark_scores_both_rates_on_the_same_instants_and_resumes(tmp_path):
    from pi_gym.datasets import CollectConfig, collect

    fast = CollectConfig(
        "go1", controller="reference", control_dt=0.01, seconds=2.0, samples=1600, out=str(tmp_path / "fast")
    )
    collect(fast, progress=False)
    records, scratch = tmp_path / "sample_rate.json", tmp_path / "runs"
    args = [sys.executable, ROOT / "benchmarks" / "sample_rate.py", "--data", fast.out, "--scratch", scratch,
            "--models", "mlp", "--window", "4", "--first", "20", "--stride", "2", "--epochs", "1",
            "--json", records]  # fmt: skip
    subprocess.run([*args, "--seeds", "0"], check=True, capture_output=True, text=True)
    first = json.loads(records.read_text())["runs"]
    settings = [(r["rate_hz"], r["window"], r["span_ms"]) for r in first]
    assert settings == [(50, 4, 80), (100, 4, 40), (100, 8, 80)]
    result = subprocess.run([*args, "--seeds", "0,1"], check=True, capture_output=True, text=True)
    runs = json.loads(records.read_text())["runs"]
    assert runs[:3] == first and [r["seed"] for r in runs[3:]] == [1, 1, 1]  # seed 0 kept, not trained again
    assert "seed 0:" not in result.stdout and "mlp slow seed 1:" in result.stdout
    assert len({r["test_windows"] for r in runs}) == 1 and len({r["train_windows"] for r in runs}) == 1
    # tested at every slow-rate step from --first on: each 2 s test episode (100 slow steps) gives 80 windows
    assert runs[0]["test_windows"] % 80 == 0
    # the same instants: the feet near a contact change differ only by flickers too short for the slow rate
    assert max(r["feet_near"] for r in runs) - min(r["feet_near"] for r in runs) < 0.02
    assert all(0 <= r["near"][0] <= r["near"][1] <= 1 for r in runs)
    assert all(r["state_accuracy"] <= r["tolerant_state_accuracy"] <= 1 for r in runs)
    assert all(r["provenance"]["commit"] for r in runs)
    table = [line for line in result.stdout.splitlines() if line.startswith("| mlp |")]
    assert len(table) == 3 and all(line.count(" / ") == 2 for line in table)  # 2 seeds, then the near shares
    assert sum(line.startswith("- mlp: fast") for line in result.stdout.splitlines()) == 2
    assert any((scratch / "fast-every2").glob("shard-*.h5"))
    cards = {r: json.loads((scratch / r / "card.json").read_text()) for r in ("fast-w4-mlp-0",
             "fast-every2-w4-mlp-0")}  # fmt: skip
    fast_command, slow_command = (card["dataset"]["commands"][0] for card in cards.values())
    assert "--control-dt 0.01 " in fast_command and cards["fast-w4-mlp-0"]["control_dt"] == 0.01
    assert slow_command.endswith("# then: pi-gym collect, decimated: one sample in 2")
    assert cards["fast-every2-w4-mlp-0"]["control_dt"] == 0.02
    other = subprocess.run([*args, "--epochs", "2"], capture_output=True, text=True)  # the last one counts
    assert other.returncode != 0 and "(epochs: 1 there, 2 here)" in other.stderr.splitlines()[-1]
    # new records, but the scratch folder's models of 1 epoch are not taken for models of 2
    command = [*args[:-1], tmp_path / "new.json", "--epochs", "2"]
    fresh = subprocess.run(command, capture_output=True, text=True)
    assert fresh.returncode != 0 and "trained with another config (epochs: 1 there, 2 here)" in fresh.stderr
    assert not list(scratch.glob("fast-every2.partial*"))  # the decimated copy was written whole


def test_cross_robot_benchmark_trains_on_the_asked_signals_and_flips_mini_cheetahs_joints(tmp_path):
    from pi_gym.datasets import CollectConfig, RolloutDataset, collect

    for robot in ("go1", "mini_cheetah"):
        collect(CollectConfig(robot, controller="reference", seconds=1.0, samples=800,
                              out=str(tmp_path / "data" / robot)), progress=False)  # fmt: skip
    out = tmp_path / "runs"
    args = [sys.executable, ROOT / "benchmarks" / "cross_robot.py", "--data", tmp_path / "data", "--robots",
            "go1,mini_cheetah", "--held-out", "mini_cheetah", "--model", "mlp", "--joint-axes", "canonical",
            "--stride", "5", "--epochs", "1", "--out", out]  # fmt: skip
    asked = ["--signals", "foot_vel,base_lin_acc", "--seed", "3"]
    subprocess.run([*args, *asked], check=True, capture_output=True)
    # a finished run of other signals is not taken for the one asked
    other = subprocess.run([*args, "--signals", "foot_vel", "--seed", "3"], capture_output=True, text=True)
    assert other.returncode != 0 and "holds a model trained with another config (signals:" in other.stderr
    averaged = subprocess.run([*args, *asked, "--average-last", "1"], capture_output=True, text=True)
    assert averaged.returncode != 0 and "average_last" in averaged.stderr  # nor one of another recipe
    card = json.loads((out / "without-mini_cheetah" / "card.json").read_text())
    assert card["signals"] == ["foot_vel", "base_lin_acc"] and card["training"]["seed"] == 3
    (row,) = json.loads((out / "results-mini_cheetah.json").read_text())
    assert row["provenance"]["commit"]  # which code made the row
    assert row["train"] == ["go1"] and set(row["held_out_metrics"]) == {"training", "own"}
    assert all(0 <= m["state_accuracy"] <= 1 for m in row["held_out_metrics"].values())
    # mini_cheetah's HFE and KFE turn about -y of its base: the canonical copy negates them, and only them
    native = RolloutDataset(tmp_path / "data" / "mini_cheetah").read(0, ("signals",))["signals"]
    canonical = RolloutDataset(out / "canonical-data" / "mini_cheetah").read(0, ("signals",))["signals"]
    names = list(RolloutDataset(tmp_path / "data" / "mini_cheetah").file_layout.feature_names)
    joints = ("joint_pos/", "joint_vel/", "joint_torque/")
    flipped = [n.startswith(joints) and n.endswith(("/HFE", "/KFE")) for n in names]
    assert sum(flipped) == 3 * 4 * 2  # three joint signals, four legs, two sagittal joints
    np.testing.assert_array_equal(canonical, np.where(flipped, -native, native))
    assert not (out / "canonical-data" / "go1").exists()  # go1's axes are already canonical
    # adapted to mini_cheetah by a teacher of later samples: both models scored on its test episodes
    adapt = tmp_path / "adapt"
    subprocess.run([*args[:-1], adapt, "--adapt", "--teacher-window", "6", "--teacher-lead", "2", "--rounds",
                    "2"], check=True, capture_output=True)  # fmt: skip
    (row,) = json.loads((adapt / "results-mini_cheetah.json").read_text())
    assert set(row["held_out_metrics"]) == {
        "test split, own",
        "test split, adapted",
        "test split, adapted, round 2",
    }
    assert set(row["teachers"]) == {"test split, teacher", "test split, teacher, round 2"}
    # the second round's teacher learnt beside the first's labels of mini_cheetah, and labels for the model
    again = json.loads((adapt / "teacher-round-2-of-mini_cheetah" / "card.json").read_text())
    assert again["training"]["lead"] == 2 and again["training"]["teacher"] == [
        str(adapt / "teacher-without-mini_cheetah")
    ]
    assert again["robots"] == ["go1", "mini_cheetah"]
    second = json.loads((adapt / "adapted-to-mini_cheetah-round-2" / "card.json").read_text())
    assert second["training"]["teacher"] == [str(adapt / "teacher-round-2-of-mini_cheetah")]
    no_adapt = subprocess.run([*args[:-1], tmp_path / "bad", "--rounds", "2"], capture_output=True, text=True)
    assert no_adapt.returncode != 0 and "--rounds counts the rounds of --adapt" in no_adapt.stderr
    teacher = json.loads((adapt / "teacher-without-mini_cheetah" / "card.json").read_text())
    assert teacher["window"] == 6 and teacher["training"]["lead"] == 2 and teacher["model"]["kind"] == "mlp"
    adapted = json.loads((adapt / "adapted-to-mini_cheetah" / "card.json").read_text())
    assert adapted["robots"] == ["go1", "mini_cheetah"]
    assert adapted["training"]["unlabelled"] == [str(adapt / "canonical-data" / "mini_cheetah")]
    # a vote of two teachers (the first one reused, the second of seed 100) labels for a model of its own
    # beside the model trained on both robots' labels, mini_cheetah's too: what true labels give; only the
    # windows the vote is sure of
    vote = ["--adapt", "--teacher-window", "6", "--teacher-lead", "2", "--teachers", "2", "--ceiling",
            "--teacher-confidence", "0.2"]  # fmt: skip
    subprocess.run([*args[:-1], adapt, *vote], check=True, capture_output=True)
    (row,) = json.loads((adapt / "results-mini_cheetah.json").read_text())
    assert set(row["teachers"]) == {
        "test split, teacher",
        "test split, vote of 2 teachers",
        "train split, labels kept at 0.2",
    }
    assert json.loads((adapt / "with-all" / "card.json").read_text())["robots"] == ["go1", "mini_cheetah"]
    assert 0 < row["ceiling"]["test split, all robots labelled"]["state_accuracy"] <= 1
    voted = json.loads((adapt / "adapted-to-mini_cheetah-vote-2-confident-0.2" / "card.json").read_text())
    assert voted["training"]["teacher_confidence"] == 0.2
    kept = row["teachers"]["train split, labels kept at 0.2"]
    assert 0 < kept["kept"] <= 1 and 0 < kept["state_accuracy"] <= 1
    first, second = adapt / "teacher-without-mini_cheetah", adapt / "teacher-without-mini_cheetah-seed-100"
    assert voted["training"]["teacher"] == [str(first), str(second)]
    assert json.loads((second / "card.json").read_text())["training"]["seed"] == 100
    both = subprocess.run([*args[:-1], tmp_path / "bad", "--adapt", "--teachers", "2", "--rounds", "2"],
                          capture_output=True, text=True)  # fmt: skip
    assert both.returncode != 0 and "--teachers counts the teachers of one round" in both.stderr


def test_contact_head_benchmark_times_a_raw_window_head_in_the_step_loop():
    result = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "contact_head.py", "--head", "b2-mlp", "--json"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    speed = json.loads(result.stdout.strip().splitlines()[-1])["speed"]
    assert {v["batch"] for v in speed["predict"].values()} == {1, 64}
    assert all(v["us_per_call"] > 0 for v in speed["predict"].values())
    assert {"no head", "b2-mlp (mlp) / torch"} <= set(speed["step"])  # the head given its window
    assert all(v["us_per_step"] > 0 for v in speed["step"].values())


def test_pi_window_benchmark_trains_the_hybrid_on_both_inputs_and_resumes(tmp_path):
    from pi_gym.datasets import CollectConfig, collect

    data = CollectConfig("go1", controller="reference", seconds=2.0, samples=2000, out=str(tmp_path / "data"))
    collect(data, progress=False)
    records = tmp_path / "pi_window.json"
    args = [sys.executable, ROOT / "benchmarks" / "pi_window.py", "--data", data.out, "--gaits", "trot",
            "--epochs", "1", "--first", "20", "--stride", "5", "--json", records]  # fmt: skip
    subprocess.run([*args, "--seeds", "0"], check=True, capture_output=True, text=True)
    first = json.loads(records.read_text())["runs"]
    assert [(r["model"], r["seed"]) for r in first] == [("mlp", 0), ("light_cnn", 0), ("hybrid", 0)]
    result = subprocess.run([*args, "--seeds", "0,1"], check=True, capture_output=True, text=True)
    runs = json.loads(records.read_text())["runs"]
    assert runs[:3] == first  # seed 0 is kept, not trained again
    assert [(r["model"], r["seed"]) for r in runs[3:]] == [("mlp", 1), ("light_cnn", 1), ("hybrid", 1)]
    assert "mlp seed 0" not in result.stdout and "mlp seed 1" in result.stdout
    assert all(0 <= r["state_accuracy"] <= 1 and 0 < r["leg_avg_accuracy"] <= 1 for r in runs)
    assert all(r["provenance"]["commit"] for r in runs)
    assert len({r["test_windows"] for r in runs}) == 1  # every model on the same test windows
    table = [line for line in result.stdout.splitlines() if line.startswith("| trot |")]
    assert len(table) == 3 and all(line.count(" / ") == 1 for line in table)  # two seeds a row
    assert sum(line.startswith("- trot: hybrid - ") for line in result.stdout.splitlines()) == 2
    other = subprocess.run([*args, "--epochs", "2"], capture_output=True, text=True)  # the last one counts
    assert other.returncode != 0 and "(epochs: 1 there, 2 here)" in other.stderr.splitlines()[-1]


def test_the_hybrid_reads_both_the_pi_tiles_and_the_raw_window():
    import torch

    from pi_gym.contact.hybrid import Pair, build

    torch.manual_seed(0)
    x = Pair(torch.randint(0, 256, (4, 18, 3, 20, 20), dtype=torch.uint8), torch.randn(4, 10, 54))
    model, reads = build("hybrid", x)
    assert reads == "both" and model(x).shape == (4, 16)
    model(x).sum().backward()
    for branch in (model.light.encoder, model.mlp.net):  # each input reaches the logits
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in branch.parameters())
    changed = Pair(x.tiles, x.windows + 1.0)
    assert not torch.allclose(model.eval()(x), model(changed))  # the raw window changes the output
    changed = Pair(255 - x.tiles, x.windows)
    assert not torch.allclose(model(x), model(changed))  # and so do the images


def test_contact_aliasing_counts_the_hops_a_sample_period_hides():
    from pi_gym.datasets import aliasing

    # one foot at the physics rate, sampled every 2 steps (at steps 1, 3, 5, 7, 9): a hop of one step that an
    # instant falls in, one of two steps, and one of one step between instants, which the samples miss
    contact = np.array([[1], [0], [1], [1], [0], [0], [1], [1], [0], [1]], dtype=bool)
    assert aliasing.airborne_spells(contact) == [(0, 1, 2), (0, 4, 6), (0, 8, 9)]
    height = np.where(contact, -1e-4, np.arange(10.0)[:, None] * 1e-3)  # in the air: 1 mm more a step
    stats = aliasing.aliasing([contact], [height], 2, 0.5)
    assert stats["seconds"] == 5.0 and stats["airborne_share"] == 2 / 5
    assert stats["lift_offs_per_foot_s"] == 3 / 5 and stats["sampled_lift_offs_per_foot_s"] == 2 / 5
    assert (
        stats["spells_shorter_than_a_sample"] == 2 / 3
        and stats["airborne_samples_in_shorter_spells"] == 1 / 2
    )
    assert stats["shorter_spells_median_top_mm"] == pytest.approx(4.5)  # short spells' tops: 1 and 8 mm
    # sampled in the air at steps 1 (1 mm up) and 5 (5 mm up): above a 2 mm clearance, one of five samples
    assert stats["airborne_share_above_clearance"] == 1 / 5
    # a real env: standing still lifts no foot; the perturbed pose makes them hop, more than the samples see
    args = ["--robots", "go1", "--episodes", "1", "--seconds", "2", "--sample-dt", "0.02", "--json"]
    script = ROOT / "benchmarks" / "contact_aliasing.py"
    result = subprocess.run([sys.executable, script, *args], check=True, capture_output=True, text=True)
    stand, perturb = json.loads(result.stdout)
    assert (stand["behaviour"], perturb["behaviour"]) == ("stand", "perturb") and stand["physics_dt"] == 0.002
    assert stand["sample_dt"] == 0.02
    assert perturb["airborne_share"] > 0.05 > stand["airborne_share"]
    assert perturb["lift_offs_per_foot_s"] > perturb["sampled_lift_offs_per_foot_s"] > 0
    assert 0 < perturb["shorter_spells_median_top_mm"] < 10  # a hop: above the ground, below a centimetre


def test_contact_benchmark_reports_the_committed_table2_cells():
    result = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "contact.py", "report", "--protocol", "table2"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    records = [json.loads(p.read_text()) for p in (ROOT / "benchmarks/results/contact/table2").glob("*.json")]
    state = result.stdout.split("leg avg. acc. %")[0]
    for r in records:  # a force threshold has one seed: its cell is its record's value
        if r["model"] == "grf" and r["train"] == "stable":
            value = 100 * r["tests"]["stable"]["state_accuracy"]
            assert re.search(rf"\| {r['gait']} \| stable \| stable \|.* {value:.2f} \|", state)
    assert re.search(r"\| trot \| stable \| stable \|.* \| 99\.46 / 96\.69 \|\n", state)
    assert "Tests score every step of the test episodes from step 149; split by episode; " in result.stdout
    missing = {"concat_cnn", "lin_cnn"} - {r["model"] for r in records}  # what the report says it waits for
    assert ("No records yet of" in result.stdout) == bool(missing)


def test_history_probe_reads_each_episode_s_dynamics_and_keeps_one_sub_image(tmp_path):
    spec = importlib.util.spec_from_file_location("history_probe", ROOT / "benchmarks" / "history_probe.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    data = probe.collect(envs=2, steps=60, episode_steps=25, seed=0)
    dynamics = data["targets"][:, : len(DYNAMICS)]
    for episode in np.unique(data["episode"]):  # drawn at the reset: one value per episode
        assert np.ptp(dynamics[data["episode"] == episode], axis=0).max() == 0
    low, high = B2_HISTORY_ENV["friction"]
    assert len(np.unique(data["episode"])) >= 4 and np.all((low <= dynamics[:, 0]) & (dynamics[:, 0] <= high))
    assert np.array_equal(data["stack"][:, -data["proprio"].shape[1] :], data["proprio"])  # ends at this step
    image = data["joint_pos"][:4]  # (4, 3, 40, 40): 2 x 2 leg tiles of 20 x 20, polar the bottom-left 10 x 10
    kept = probe.keep_subimage(image, "polar")
    tiles, kept_tiles = (x.reshape(4, 3, 2, 20, 2, 20) for x in (image, kept))
    assert np.array_equal(kept_tiles[:, :, :, 10:, :, :10], tiles[:, :, :, 10:, :, :10]) and image.any()
    assert kept.sum() == kept_tiles[:, :, :, 10:, :, :10].sum()  # every other pixel blanked
    out, script = tmp_path / "probe.json", ROOT / "benchmarks" / "history_probe.py"
    args = ["--envs", "2", "--steps", "60", "--episode-steps", "25", "--epochs", "1", "--seeds", "0,1"]
    result = subprocess.run([sys.executable, script, *args, "--models", "proprio,pi:polar", "--json", out],
                            check=True, capture_output=True, text=True)  # fmt: skip
    runs = json.loads(out.read_text())["runs"]
    assert [r["seed"] for r in runs] == [0, 1] and runs[0]["r2"] != runs[1][
        "r2"
    ]  # each seed its own rollouts
    assert set(runs[0]["r2"]) == {"proprio", "pi:polar"} and len(runs[0]["r2"]["proprio"]) == len(
        probe.TARGETS
    )
    assert all(r["provenance"]["commit"] for r in runs)
    assert re.search(r"\| `pi:polar` \| -?\d\.\d\d \[", result.stdout)
    again = subprocess.run([sys.executable, script, *args, "--models", "proprio,pi:polar", "--json", out],
                           check=True, capture_output=True, text=True)  # fmt: skip
    assert "seed 0 proprio:" not in again.stdout and again.stdout.endswith(result.stdout.split("\n\n", 1)[1])
    wrong = subprocess.run([sys.executable, script, "--models", "pi,pi:gaf"], capture_output=True, text=True)
    assert wrong.returncode == 2 and "unknown model pi:gaf; expected one of proprio, proprio-stack, pi" in (
        wrong.stderr
    )
