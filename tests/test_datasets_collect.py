"""Collecting rollout datasets: sample counts, resumption, damaged shards, worker processes and Ray."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

import h5py
import numpy as np
import pytest

from pi_gym.datasets import CollectConfig, RolloutDataset, collect, read_index
from pi_gym.datasets.collect import _plan, software_versions
from pi_gym.datasets.format import STEP_FIELDS, read_episode
from pi_gym.envs import CONTROLLERS, LocomotionEnv
from pi_gym.envs.gaits import GaitController


def config(tmp_path, name="data", **kwargs) -> CollectConfig:
    settings = {
        "gaits": ("trot", "crawl"), "samples": 200, "episodes_per_shard": 2, "seconds": 1.0,
        "controller": "reference",
    }  # fmt: skip
    return CollectConfig("go1", out=str(tmp_path / name), **{**settings, **kwargs})


def test_the_sample_count_lands_within_one_episode_and_the_bar_ends_at_it(tmp_path, capsys):
    cfg = config(tmp_path, samples=120)  # 50-step episodes: 3 of them, unless one falls
    summary = collect(cfg, progress=True, log=lambda _: None)
    steps = sum(e.steps for e in RolloutDataset(cfg.out).episodes)
    assert summary["samples"] == steps and 120 <= steps < 120 + cfg.episode_steps
    assert summary == {"shards": 2, "samples": steps, "resumed": 0, "recollected": 0, "collected": 2}
    bar = capsys.readouterr().err.split("\r")[-1]
    assert f"{steps}/{steps}" in bar and "100%" in bar


def test_resume_after_a_kill_keeps_finished_shards(tmp_path):
    cfg = config(tmp_path)
    collect(cfg, progress=False)
    out = tmp_path / "data"
    finished = sorted(p.name for p in out.glob("shard-*.h5"))
    stamp = {p: (out / p).stat().st_mtime_ns for p in finished}
    (out / "shard-00099.h5.partial").write_bytes(b"half a shard")  # a kill mid-write
    summary = collect(config(tmp_path, samples=400), progress=False)
    assert summary["resumed"] == len(finished) and 400 <= summary["samples"] < 450
    assert summary["collected"] == summary["shards"] - len(finished) and summary["recollected"] == 0
    assert all((out / p).stat().st_mtime_ns == stamp[p] for p in finished)  # untouched
    assert not list(out.glob("*.partial"))


def test_the_plan_is_the_shortest_run_of_episodes_from_episode_0_that_reaches_the_samples(tmp_path):
    cfg = config(tmp_path, samples=250)  # 50-step episodes, 2 a shard
    assert _plan(cfg, {}) == [(0, 2), (1, 2), (2, 1)]
    # episode 1 fell after 20 steps: shard 2 needs its second episode, not a new shard 3 of one episode
    assert _plan(cfg, {0: [50, 20], 1: [50, 50], 2: [50]}) == [(2, 2)]
    # a kill left shard 0 unwritten: it is planned first, the rest of the run as before
    assert _plan(cfg, {1: [50, 50]}) == [(0, 2), (2, 1)]
    assert _plan(cfg, {0: [50, 50], 1: [50, 50], 2: [50]}) == []
    assert _plan(cfg, {0: [50, 50], 1: [50, 50], 2: [50, 50]}) == []  # more than the run: nothing to do


def test_a_killed_and_resumed_collection_writes_the_episodes_of_an_uninterrupted_one(tmp_path):
    whole, killed = config(tmp_path, "whole", samples=350), config(tmp_path, "killed", samples=350)
    collect(whole, progress=False)
    collect(killed, progress=False)
    for index in (0, 3):  # shards a kill left unwritten, at the start and the end
        killed.shard_path(index).unlink()
    summary = collect(killed, workers=2, progress=False)
    assert summary["resumed"] == 2 and summary["collected"] == 2
    names = sorted(p.name for p in Path(whole.out).glob("shard-*.h5"))
    assert names == sorted(p.name for p in Path(killed.out).glob("shard-*.h5"))
    for name in names:
        episodes = read_index(Path(whole.out) / name)[1]
        again = read_index(Path(killed.out) / name)[1]
        assert [(e.attrs["seed"], e.steps) for e in episodes] == [(e.attrs["seed"], e.steps) for e in again]
        np.testing.assert_array_equal(
            read_episode(episodes[-1])["signals"], read_episode(again[-1])["signals"]
        )


def test_a_collection_grown_later_fills_its_short_last_shard_with_the_next_episodes(tmp_path):
    collect(config(tmp_path, samples=120), progress=False)  # shard 0: episodes 0 and 1, shard 1: episode 2
    summary = collect(config(tmp_path, samples=200), progress=False)
    assert summary == {"shards": 2, "samples": 200, "resumed": 1, "recollected": 0, "collected": 1}
    seeds = [e.attrs["seed"] for e in RolloutDataset(tmp_path / "data").episodes]
    assert seeds == [0, 1, 2, 3]  # no gap: episode 3 joins shard 1, not a new shard of its own


def test_a_damaged_shard_is_collected_again_and_counted_as_such(tmp_path):
    cfg = config(tmp_path)
    first = collect(cfg, progress=False)
    victim = cfg.shard_path(1)
    original = read_episode(read_index(victim)[1][0])
    victim.write_bytes(victim.read_bytes()[:2000])
    messages = []
    summary = collect(cfg, progress=False, log=messages.append)
    assert len(messages) == 1 and messages[0].startswith(
        "re-collecting shard-00001.h5 (damaged: not a readable"
    )
    assert str(victim) not in messages[0] and messages[0].count("shard-00001.h5") == 1  # named once
    assert summary["resumed"] == first["shards"] - 1 and summary["recollected"] == 1
    assert summary["collected"] == 1 and summary["samples"] == first["samples"]
    again = read_episode(read_index(victim)[1][0])
    for name in STEP_FIELDS:
        np.testing.assert_array_equal(again[name], original[name], err_msg=name)  # the same episode


def test_resuming_with_other_settings_is_refused(tmp_path):
    collect(config(tmp_path), progress=False)
    with pytest.raises(
        ValueError,
        match=r"h5 was collected with other settings \(gaits: \['trot', 'crawl'\] there, \['crawl'\] here\);",
    ):
        collect(config(tmp_path, gaits=("crawl",)), progress=False)


def test_every_shard_records_its_software_and_resuming_on_other_software_warns(tmp_path):
    cfg = config(tmp_path)
    collect(cfg, progress=False)
    versions = software_versions()
    assert {"python", "pi-gym", "mujoco", "numpy"} <= set(versions)
    assert read_index(cfg.shard_path(0))[0].software == versions
    with h5py.File(cfg.shard_path(0), "a") as f:  # as if written on a machine with another MuJoCo
        f.attrs["software"] = json.dumps({**versions, "mujoco": "0.0.1"})
    with h5py.File(cfg.shard_path(1), "a") as f:  # as if written before pi-gym recorded it
        del f.attrs["software"]
    assert read_index(cfg.shard_path(1))[0].software is None
    collect(cfg, progress=False)  # nothing to collect: nothing mixed, no warning
    with pytest.warns(UserWarning, match=r"2 of the \d+ shards kept .* 'mujoco': '0\.0\.1'") as caught:
        collect(config(tmp_path, samples=400), progress=False)
    assert len(caught) == 1


def test_the_controller_is_a_parameter_recorded_in_every_shard(tmp_path, monkeypatch):
    class Fast(GaitController):
        env_kwargs: ClassVar[dict[str, Any]] = {
            "action_scale": 1.0,
            "control_dt": 0.01,
        }  # its rate is the default

    monkeypatch.setitem(CONTROLLERS, "reference-100hz", Fast)
    cfg = config(
        tmp_path, samples=100, controller="reference-100hz", controller_settings={"step_height": 0.05}
    )
    assert cfg.episode_steps == 100
    collect(cfg, progress=False)
    ds = RolloutDataset(cfg.out)
    assert [e.steps for e in ds.episodes] == [100] and ds.meta.dt == pytest.approx(0.01)
    assert (ds.meta.controller, ds.meta.controller_settings) == ("reference-100hz", {"step_height": 0.05})
    settings = json.loads(ds.episodes[0].attrs["controller"])  # each episode: the settings it walked with
    assert settings == Fast(LocomotionEnv("go1"), "trot", step_height=0.05).settings
    slower = replace(cfg, control_dt=0.02)  # a rate given explicitly wins
    assert (slower.episode_steps, slower.env_kwargs["control_dt"]) == (50, 0.02)


def test_the_mpc_collects_at_any_rate_the_settings_record(tmp_path):
    assert CollectConfig("go1").control_dt == 0.02  # the controller's own rate, resolved
    cfg = CollectConfig("go1", out=str(tmp_path / "fast"), samples=100, seconds=1.0, control_dt=0.01)
    assert cfg.settings()["control_dt"] == 0.01 and cfg.episode_steps == 100
    collect(cfg, progress=False)
    ds = RolloutDataset(cfg.out)
    assert ds.meta.dt == pytest.approx(0.01) and [e.steps for e in ds.episodes] == [100]
    assert ds.meta.collection["control_dt"] == 0.01
    with pytest.raises(ValueError, match=r"control_dt is a step in seconds > 0, got 0.0"):
        CollectConfig("go1", control_dt=0.0)


def test_the_default_controller_is_the_mpc_and_its_stance_feet_hold(tmp_path):
    cfg = CollectConfig("go1", out=str(tmp_path / "mpc"), samples=150, seconds=3.0, terrains=("flat",))
    assert cfg.controller == "mpc"
    collect(cfg, progress=False)
    ds = RolloutDataset(cfg.out)
    assert ds.meta.controller == "mpc" and ds.meta.dt == pytest.approx(0.02)
    settings = json.loads(ds.episodes[0].attrs["controller"])
    assert (settings["controller"], settings["gait"], settings["min_force"]) == ("mpc", "trot", 0.1)
    episode = read_episode(ds.episodes[0])
    stance = episode["contact"].astype(bool)
    assert 0.2 < stance.mean() < 0.9  # a trot: feet alternate between stance and swing
    assert np.mean(episode["foot_speed"][stance] > 0.1) < 0.1  # stance feet hold (the MPC's slip goal)


def test_bad_collect_config():
    with pytest.raises(ValueError, match="unknown robot"):
        CollectConfig("spot")
    with pytest.raises(ValueError, match="frictions must be > 0"):
        CollectConfig("go1", frictions=(0.0,))
    with pytest.raises(ValueError, match="unknown gait"):
        CollectConfig("go1", gaits=("bound",))
    with pytest.raises(
        ValueError, match=r"controller settings of 'reference': unexpected keyword argument 'mu'"
    ):
        CollectConfig("go1", controller="reference", controller_settings={"mu": 0.4})
    with pytest.raises(
        ValueError, match=r"controller settings of 'mpc': multiple values for argument 'gait'"
    ):
        CollectConfig("go1", controller_settings={"gait": "crawl"})
    assert CollectConfig("go1", controller_settings={"mu": 0.4}).controller_settings == {"mu": 0.4}
    with pytest.raises(ValueError, match=r"unknown controller 'qp'; choose from \['mpc', 'reference'\]"):
        CollectConfig("go1", controller="qp")


def test_ray_collects_the_same_shards_as_the_process_pool(tmp_path):
    import ray  # in the dev extra: this test runs wherever the test suite does

    pool, remote = config(tmp_path, "pool", samples=150), config(tmp_path, "ray", samples=150)
    collect(pool, workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)  # a local runtime, nothing external
    try:
        collect(remote, ray_address="local", progress=False)
    finally:
        ray.shutdown()
    names = sorted(p.name for p in Path(pool.out).glob("shard-*.h5"))
    assert names == sorted(p.name for p in Path(remote.out).glob("shard-*.h5")) and len(names) == 2
    for name in names:
        (meta, episodes), (other_meta, other_episodes) = (
            read_index(pool.shard_path(0).parent / name),
            read_index(remote.shard_path(0).parent / name),
        )
        assert replace(meta, collection=None) == replace(other_meta, collection=None)
        assert {**meta.collection, "out": ""} == {**other_meta.collection, "out": ""}  # all but the folder
        for x, y in zip(episodes, other_episodes, strict=True):
            assert x.attrs == y.attrs and x.steps == y.steps
            arrays, others = read_episode(x), read_episode(y)
            for field in STEP_FIELDS:
                np.testing.assert_array_equal(arrays[field], others[field], err_msg=f"{name} {field}")
