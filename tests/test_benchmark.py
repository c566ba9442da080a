"""The RL benchmark's harness: a tiny set run end to end, stopped and resumed; fixed episodes; statistics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_util import make_vec_env

from pi_gym.policies import TemporalCNN
from pi_gym.policies.ablations import ShuffledTiles
from pi_gym.policies.benchmark import (
    BenchmarkSet,
    finished,
    load_runs,
    plot_curves,
    run_set,
    table,
    throughput,
)
from pi_gym.policies.evaluation import EVAL_SEED, run_episodes
from pi_gym.policies.sets import SETS
from pi_gym.policies.train import RunConfig
from pi_gym.provenance import code_version
from pi_gym.records import claimed, mean_ci
from pi_gym.sb3 import make_sb3_vec_env

TINY = BenchmarkSet(
    "tiny", "test/StoppingAnt-v0", {"max_episode_steps": 20}, modes=("raw", "proprio"), seeds=(0,),
    timesteps=256, n_envs=2, algo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1}, reference="raw",
    metrics=("return", "length"), eval_freq=128, eval_episodes=2, final_episodes=3,
    baselines={"stand": {"env_kwargs": {}, "what": "zero torques"}},
)  # fmt: skip


def _records(results: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted((results / "tiny").glob("*/run.json"))}


def test_a_claim_is_held_by_one_process_and_dies_with_it(tmp_path):
    code = (
        "import sys, time; from pathlib import Path; from pi_gym.records import claimed\n"
        "with claimed(Path(sys.argv[1])) as mine:\n    print(mine, flush=True); time.sleep(60)"
    )
    holder = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "True"
        with claimed(tmp_path) as mine:
            assert not mine  # another live process holds it
    finally:
        holder.kill()
        holder.wait()
    with claimed(tmp_path) as mine:
        assert mine  # its process is gone, and the claim with it: no stale claim, whatever its file says
        assert (tmp_path / "claim").read_text() == str(os.getpid())


def test_a_set_runs_end_to_end_is_stopped_and_resumes_to_the_same_records(tmp_path, stopping_ant):
    results, scratch = tmp_path / "results", tmp_path / "scratch"
    finished_folders: list[str] = []
    # the whole set in one go, in another results folder: the grid a resumed queue must give
    ends: list[int] = []
    whole = run_set(
        TINY, tmp_path / "whole", tmp_path / "whole-scratch", log=lambda _: None,
        on_finished=lambda _: ends.append(stopping_ant.steps),
    )  # fmt: skip
    assert [(r["config"]["obs"], r["config"]["seed"]) for r in whole] == [("raw", 0), ("proprio", 0)]
    # stop the queue in its second run's second rollout, after its resume point at step 128: the run's last
    # steps are that rollout's 128, the curve's point at 256 (2 episodes of 20) and the final 3 episodes
    stopping_ant.steps, stopping_ant.stop_at = 0, ends[1] - 40 - 60 - 64
    with pytest.raises(RuntimeError, match="stopped"):
        run_set(TINY, results, scratch, on_finished=lambda f: finished_folders.append(f.name))
    assert finished_folders == ["raw-0"] and list(_records(results)) == ["raw-0"]
    first = (results / "tiny" / "raw-0" / "run.json").read_text()
    with claimed(scratch / "tiny" / "proprio-0") as free:
        assert free  # the stopped run let go of its claim
    stopping_ant.stop_at = None
    logged: list[str] = []
    resumed = run_set(TINY, results, scratch, log=logged.append)
    assert [r["config"]["obs"] for r in resumed] == ["proprio"]  # the finished run is not trained again
    assert any(line.startswith("resuming") for line in logged)
    assert (results / "tiny" / "raw-0" / "run.json").read_text() == first
    records, reference = _records(results), _records(tmp_path / "whole")
    assert list(records) == list(reference) == ["proprio-0", "raw-0"]
    commit = code_version()["commit"]
    for name, record in records.items():
        assert record["config"] == reference[name]["config"]
        assert record["trained_steps"] == 256 and record["final"]["episodes"] == 3
        assert all(s["commit"] == commit and "packages" in s for s in record["segments"])
        evaluations = json.loads((results / "tiny" / name / "evaluations.json").read_text())
        assert [e["seed"] for e in evaluations["final"]] == [EVAL_SEED + i for i in range(3)]
        # the learning curve's points sit on the same steps whether the run was stopped or not
        whole_curve = json.loads((tmp_path / "whole" / "tiny" / name / "evaluations.json").read_text())
        assert [p["timesteps"] for p in evaluations["curve"]] == [
            p["timesteps"] for p in whole_curve["curve"]
        ]
    assert [s["from_step"] for s in records["proprio-0"]["segments"]] == [0, 128]
    assert [s["from_step"] for s in records["raw-0"]["segments"]] == [0]
    # an uninterrupted run is reproducible: the same seed trains the same policy on the same episodes
    assert records["raw-0"]["final"] == reference["raw-0"]["final"]
    # the table and the curves read what was committed
    rows = {row["mode"]: row for row in table(TINY, results)}
    assert set(rows) == {"raw", "proprio", "stand"}
    assert rows["raw"]["return"][0] == pytest.approx(records["raw-0"]["final"]["return"])
    assert rows["proprio"]["return_diff"][3] == [
        pytest.approx(records["proprio-0"]["final"]["return"] - records["raw-0"]["final"]["return"])
    ]
    assert rows["proprio"]["parameters"] != rows["raw"]["parameters"]
    assert rows["stand"]["length"][0] == 20  # Ant-v5 lying still does not fall in 20 steps
    plot_curves(TINY, results, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert set(load_runs(TINY, results)) == {"raw", "proprio"}


def test_a_record_of_another_config_is_refused_by_name(tmp_path):
    folder = tmp_path / "tiny" / "raw-0"
    folder.mkdir(parents=True)
    record = {"config": {**TINY.config("raw", 0).__dict__, "timesteps": 999}}
    (folder / "run.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match=r"another config \(timesteps: 999 there, 256 here\)"):
        finished(TINY, "raw", 0, tmp_path)


def test_set_and_mode_errors_name_what_is_accepted():
    with pytest.raises(ValueError, match=r"set 'ant' has no mode lstm; its modes are \['raw'"):
        SETS["ant"].check_modes(["lstm"])
    with pytest.raises(ValueError, match=r"unknown modes \['vision'\]; modes are \['raw'"):
        BenchmarkSet("x", "Ant-v5", {}, ("raw", "vision"), (0,), 1, 1, {}, reference="raw")
    done = subprocess.run(
        [sys.executable, "benchmarks/rl.py", "run", "--set", "ant", "--modes", "raw,lstm"],
        capture_output=True, text=True, cwd=Path(__file__).parents[1],
    )  # fmt: skip
    assert done.returncode == 2
    modes = "['raw', 'proprio', 'pi', 'pi+proprio', 'pi+raw']"
    assert (
        done.stderr.strip()
        .splitlines()[-1]
        .endswith(f"error: set 'ant' has no mode lstm; its modes are {modes}")
    )


def test_a_fixed_episode_set_replays_the_same_episodes_in_a_new_env():
    kwargs = {"terrain": "uneven", "friction": (0.2, 1.0), "payload": (0.0, 20.0), "latency": (0.0, 0.02)}

    def episodes(env_kwargs):
        env = make_vec_env("pi_gym/B2-v0", 3, env_kwargs={**kwargs, **env_kwargs, "max_episode_steps": 15})
        env.seed(EVAL_SEED)
        env.reset()
        infos = env.step(np.zeros((3, *env.action_space.shape), dtype=np.float32))[3]
        out = run_episodes(env, None)
        env.close()
        return out, [(i["dynamics"], i["command"].tolist()) for i in infos]

    first, drawn = episodes({})
    again, drawn_again = episodes({})
    assert first == again and drawn == drawn_again
    assert len({json.dumps(d) for d, _ in drawn}) == 3  # three episodes, three draws
    # the baselines see the same episodes: the standing robot and the gait alone draw the same dynamics
    _, stand = episodes({"action_type": "position", "gait": None})
    _, gait = episodes({"action_type": "residual", "gait": "trot"})
    assert stand == gait == drawn
    assert [e["seed"] for e in first] == [EVAL_SEED, EVAL_SEED + 1, EVAL_SEED + 2]
    assert all(e["tracking_error"] is not None and e["length"] <= 15 for e in first)


def test_shuffled_tiles_keep_each_sample_s_tiles_and_move_them():
    venv = make_sb3_vec_env("pi_gym/B2-v0", 2, window=4)
    obs = venv.reset()
    shuffled = ShuffledTiles(venv, seed=0).shuffle(obs)
    images = [k for k, v in obs.items() if v.dtype == np.uint8 and v.ndim == 4]
    side = min(obs[k].shape[-1] for k in images)

    def tiles(o, i):
        out = []
        for k in images:
            img = o[k][i]
            for r in range(0, img.shape[1], side):
                for c in range(0, img.shape[2], side):
                    out.append(img[:, r : r + side, c : c + side].tobytes())
        return out

    moved = 0
    for i in range(2):
        assert sorted(tiles(shuffled, i)) == sorted(tiles(obs, i))
        moved += tiles(shuffled, i) != tiles(obs, i)
    assert moved == 2
    for k in obs:
        assert shuffled[k].shape == obs[k].shape
    venv.close()


def test_temporal_cnn_reads_a_window_of_steps_and_names_a_bad_one():
    space = gym.spaces.Box(-np.inf, np.inf, (10 * 7,), np.float32)
    net = TemporalCNN(space, window=10, embed=8, features_dim=16)
    out = net(torch.zeros(5, 70))
    assert out.shape == (5, 16)
    with pytest.raises(ValueError, match=r"shape \(70,\), not a multiple of the window 20"):
        TemporalCNN(space, window=20)
    with pytest.raises(ValueError, match=r"at least 5 steps .* got 3"):
        TemporalCNN(space, window=3)


def test_mean_ci_is_the_percentile_bootstrap_of_the_mean():
    values = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    mean, low, high = mean_ci(values)
    assert mean == pytest.approx(6.2)
    rng = np.random.default_rng(1)
    means = values[rng.integers(0, 5, (20_000, 5))].mean(axis=1)
    assert low == pytest.approx(np.percentile(means, 2.5), abs=0.15)
    assert high == pytest.approx(np.percentile(means, 97.5), abs=0.15)
    assert mean_ci([3.0]) == (3.0, 3.0, 3.0)


def test_provenance_names_this_checkout_s_commit():
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parents[1]
    ).stdout.strip()
    assert code_version()["commit"] == head


def test_throughput_gives_a_short_training_s_rates_and_its_policy_s_parameter_count():
    config = RunConfig("Ant-v5", obs="raw", n_envs=2, timesteps=64, env_kwargs={"max_episode_steps": 50})
    rates = throughput(config)
    actor = (105 * 64 + 64) + (64 * 64 + 64) + (64 * 8 + 8) + 8  # SB3's 64-64 MLPs on Ant-v5's 105 floats
    critic = (105 * 64 + 64) + (64 * 64 + 64) + (64 + 1)
    assert rates["parameters"] == actor + critic
    assert rates["wall"] > 0 and rates["cpu"] > 0


def test_extractor_sweep_prints_a_row_per_candidate():
    script = Path(__file__).parents[1] / "benchmarks" / "extractors.py"
    result = subprocess.run(
        [sys.executable, script, "--reps", "1", "--rounds", "1"], check=True, capture_output=True, text=True
    )
    rows = [line for line in result.stdout.splitlines() if line.startswith("| ") and "x) |" in line]
    assert len(rows) == 7
    assert "| patch 5, 16 channels, fusion 16 (the default) | 71,632 |" in result.stdout
