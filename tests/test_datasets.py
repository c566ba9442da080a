"""Rollout datasets: collection, resumption, the HDF5 shards, the readers and the Mini Cheetah .mat layout."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import scipy.io

from pi_gym import DEFAULT_SIGNALS, PIObservation
from pi_gym.bounds import resolve
from pi_gym.contact.collect import CollectConfig, collect, rollout
from pi_gym.contact.data import RolloutDataset, check_shard, contact_state, statistics
from pi_gym.contact.mini_cheetah import export_mat, import_mat, lin_state
from pi_gym.envs import LocomotionEnv


def config(tmp_path, **kwargs) -> CollectConfig:
    settings = {
        "terrains": ("flat", "uneven"),
        "gaits": ("trot", "crawl"),
        "frictions": (1.0, 0.2),
        "samples": 600,
        "out": str(tmp_path / "data"),
        "episodes_per_shard": 2,
        "seconds": 1.0,
    }
    return CollectConfig("go1", **{**settings, **kwargs})


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    cfg = config(tmp_path_factory.mktemp("rollouts"))
    collect(cfg, progress=False)
    return cfg


def test_collection_writes_shards_of_episodes(dataset_dir):
    ds = RolloutDataset(dataset_dir.out)
    assert sum(e.steps for e in ds.episodes) >= 600
    combos = {(e.attrs["terrain"], e.attrs["gait"], float(e.attrs["friction"])) for e in ds.episodes}
    assert combos == set(dataset_dir.grid)
    with h5py.File(dataset_dir.shard_path(0)) as f:
        episode = f["episodes/00000"]
        assert {"signals", "clean_signals", "contact", "contact_force", "foot_speed", "command"} <= set(
            episode
        )
        assert {"robot", "terrain", "gait", "friction", "seed", "dt", "encoding_version"} <= set(
            episode.attrs
        )
        assert episode["signals"].shape[1] == 78 and episode["contact"].dtype == bool
        assert not np.array_equal(
            episode["signals"][:], episode["clean_signals"][:]
        )  # sensor noise by default


def test_episodes_are_reproducible(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, clean=True)
    again = rollout(dataset_dir, 3)
    x, contact = ds.episode(3, ds.file_signals)
    np.testing.assert_allclose(x, again["clean_signals"], atol=1e-6)
    np.testing.assert_array_equal(contact, again["contact"])


def test_resume_after_a_kill_keeps_finished_shards(tmp_path):
    cfg = config(tmp_path, samples=200)
    collect(cfg, progress=False)
    finished = sorted(p.name for p in (tmp_path / "data").glob("shard-*.h5"))
    stamp = {p: (tmp_path / "data" / p).stat().st_mtime_ns for p in finished}
    (tmp_path / "data" / "shard-00099.h5.partial").write_bytes(b"half a shard")  # a kill mid-write
    summary = collect(config(tmp_path, samples=400), progress=False)
    assert summary["resumed"] == len(finished) and summary["samples"] >= 400
    assert all((tmp_path / "data" / p).stat().st_mtime_ns == stamp[p] for p in finished)  # untouched
    assert not list((tmp_path / "data").glob("*.partial"))


def test_a_truncated_shard_is_a_clear_error_and_others_stay_readable(tmp_path):
    cfg = config(tmp_path, samples=200)
    collect(cfg, progress=False)
    victim = cfg.shard_path(1)
    victim.write_bytes(victim.read_bytes()[:2000])
    with pytest.raises(ValueError, match=r"shard-00001\.h5"):
        RolloutDataset(cfg.out)
    with pytest.raises(ValueError, match=r"shard-00001\.h5"):
        check_shard(victim)
    ds = RolloutDataset(cfg.out, skip_corrupt=True)
    assert [p.name for p, _ in ds.skipped] == ["shard-00001.h5"] and len(ds) > 0
    summary = collect(cfg, progress=False)  # rerunning collects the broken shard again
    assert summary["samples"] >= 200 and check_shard(victim) > 0


def test_windows_never_cross_episodes(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, window=10, signals=("joint_pos", "base_ang_vel"))
    x, contact = ds.raw_windows()
    assert x.shape == (len(ds), 10, 15) and contact.shape == (len(ds), 4)
    assert len(ds) == sum(e.steps - 9 for e in ds.episodes)
    first, _ = ds.episode(0)
    np.testing.assert_allclose(x[0], first[:10], atol=1e-6)
    np.testing.assert_allclose(x[ds.episodes[0].steps - 10], first[-10:], atol=1e-6)
    second, _ = ds.episode(1)
    np.testing.assert_allclose(x[ds.episodes[0].steps - 9], second[:10], atol=1e-6)  # starts a new episode


def test_pi_batches_equal_the_wrapper_streaming_the_same_episode(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, window=10, signals=DEFAULT_SIGNALS).subset([0])
    env = LocomotionEnv("go1")
    bounds = resolve(ds.layout, {s: (-50.0, 50.0) for s in DEFAULT_SIGNALS})
    batch = next(ds.pi_batches(bounds, batch_size=10_000))
    wrapper = PIObservation(env, bounds=bounds)
    x, contact = ds.episode(0)
    encoder = wrapper.encoder
    images = encoder.reset(x[:1])
    for t in range(1, 10):
        images = encoder.push(x[t : t + 1])
    for name in DEFAULT_SIGNALS:
        np.testing.assert_array_equal(batch["images"][name][0], images[name][0])
    np.testing.assert_array_equal(batch["state"], contact_state(contact[9:]))


def test_shuffled_batches_cover_every_window_once(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, window=10, signals=("joint_vel",))
    bounds = resolve(ds.layout, {"joint_vel": (-30.0, 30.0)})
    sizes = [len(b["state"]) for b in ds.pi_batches(bounds, batch_size=64, shuffle=True, seed=1)]
    assert sum(sizes) == len(ds) and all(s == 64 for s in sizes[:-1])


def test_split_by_episode(dataset_dir):
    ds = RolloutDataset(dataset_dir.out)
    parts = ds.split((0.6, 0.2, 0.2), seed=0)
    keys = [{(e.shard, e.key) for e in p.episodes} for p in parts]
    assert sum(len(k) for k in keys) == len(ds.episodes)
    assert not (keys[0] & keys[1] or keys[0] & keys[2] or keys[1] & keys[2])
    assert {e.attrs["gait"] for e in ds.filter(gait="crawl").episodes} == {"crawl"}


def test_contact_state_bits():
    np.testing.assert_array_equal(
        contact_state(np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 1, 1, 1]], bool)),
        [8, 4, 2, 1, 15],
    )


def test_statistics(dataset_dir):
    rows = statistics(RolloutDataset(dataset_dir.out))
    assert {(r["gait"], r["friction"]) for r in rows} == {
        ("trot", 0.2),
        ("trot", 1.0),
        ("crawl", 0.2),
        ("crawl", 1.0),
    }
    duty = {r["gait"]: r["duty_factor_mean"] for r in rows if r["friction"] == 1.0}
    assert duty["crawl"] > duty["trot"]  # a crawl keeps three feet down, a trot two
    assert all(0 <= r["slip_fraction"] <= 1 for r in rows)


def test_mini_cheetah_mat_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    steps = 40
    original = {
        "q": rng.normal(size=(steps, 12)),
        "qd": rng.normal(size=(steps, 12)),
        "imu_acc": rng.normal(size=(steps, 3)),
        "imu_omega": rng.normal(size=(steps, 3)),
        "p": rng.normal(size=(steps, 12)),
        "v": rng.normal(size=(steps, 12)),
        "contacts": rng.random((steps, 4)) < 0.5,
    }
    scipy.io.savemat(tmp_path / "air_walk.mat", original)
    import_mat([tmp_path / "air_walk.mat"], tmp_path / "imported")
    ds = RolloutDataset(tmp_path / "imported", window=10)
    x, contact = ds.episode(0)
    np.testing.assert_allclose(x[:, 0:3], original["q"][:, 3:6], rtol=1e-6)  # LF is the .mat's second leg
    np.testing.assert_allclose(x[:, 3:6], original["q"][:, 0:3], rtol=1e-6)  # RF is its first
    np.testing.assert_array_equal(contact[:, 0], original["contacts"][:, 1])
    lin_class = original["contacts"].astype(int) @ np.array([8, 4, 2, 1])
    np.testing.assert_array_equal(lin_state(contact), lin_class)
    export_mat(ds, 0, tmp_path / "back.mat")
    back = scipy.io.loadmat(tmp_path / "back.mat")
    for key, value in original.items():
        np.testing.assert_allclose(back[key], value.astype(float), rtol=1e-6, err_msg=key)


def test_mat_missing_field_is_named(tmp_path):
    scipy.io.savemat(tmp_path / "bad.mat", {"q": np.zeros((5, 12))})
    with pytest.raises(ValueError, match=r"bad.mat: missing fields \['qd'"):
        import_mat([tmp_path / "bad.mat"], tmp_path / "out")


def test_bad_collect_config():
    with pytest.raises(ValueError, match="unknown robot"):
        CollectConfig("spot")
    with pytest.raises(ValueError, match="frictions must be > 0"):
        CollectConfig("go1", frictions=(0.0,))
    with pytest.raises(ValueError, match="unknown gait"):
        CollectConfig("go1", gaits=("bound",))
