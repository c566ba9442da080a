"""Rollout datasets: HDF5 shards, the reader, statistics, the contact code and the Lin et al. .mat files."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io

from pi_gym import DEFAULT_SIGNALS, PIObservation
from pi_gym.bounds import resolve
from pi_gym.cli import main
from pi_gym.datasets import (
    FORMAT_VERSION,
    CollectConfig,
    RolloutDataset,
    check_shard,
    collect,
    contact_state,
    decimate,
    export_mat,
    import_mat,
    lin_state,
    read_index,
    rollout,
    state_contacts,
    statistics,
    upgrade,
    write_shard,
)
from pi_gym.datasets.format import ShardError, read_episode
from pi_gym.datasets.statistics import contact_events
from pi_gym.envs import LocomotionEnv
from pi_gym.morphology import Morphology


def config(tmp_path, **kwargs) -> CollectConfig:
    settings = {
        "terrains": ("flat", "uneven"),
        "gaits": ("trot", "crawl"),
        "frictions": (1.0, 0.2),
        "samples": 600,
        "out": str(tmp_path / "data"),
        "episodes_per_shard": 2,
        "seconds": 1.0,
        "controller": "reference",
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
    assert ds.meta.controller == "reference" and ds.meta.collection["robot"] == "go1"
    assert ds.meta.format_version == FORMAT_VERSION and ds.robot == "go1"
    with h5py.File(dataset_dir.shard_path(0)) as f:
        episode = f["episodes/00000"]
        assert {"signals", "clean_signals", "contact", "contact_force", "foot_speed", "command"} <= set(
            episode
        )
        assert {"robot", "terrain", "gait", "friction", "seed", "dt", "encoding_version"} <= set(
            episode.attrs
        )
        assert episode["signals"].shape[1] == 90 and episode["contact"].dtype == bool
        assert not np.array_equal(
            episode["signals"][:], episode["clean_signals"][:]
        )  # sensor noise by default


def test_episodes_are_reproducible(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, clean=True)
    again = rollout(dataset_dir, 3)
    x, contact = ds.episode(3, ds.file_signals)
    np.testing.assert_allclose(x, again["clean_signals"], atol=1e-6)
    np.testing.assert_array_equal(contact, again["contact"])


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
    with pytest.raises(ValueError, match=r"long enough for a window ending at step 500 \(the longest has 50"):
        ds.raw_windows(first=500)


def test_pi_batches_equal_the_wrapper_streaming_the_same_episode(dataset_dir):
    ds = RolloutDataset(dataset_dir.out, window=10, signals=DEFAULT_SIGNALS).subset([0])
    env = LocomotionEnv("go1")
    bounds = resolve(ds.layout, {s: (-50.0, 50.0) for s in DEFAULT_SIGNALS})
    batch = next(ds.pi_batches(bounds, batch_size=10_000))
    wrapper = PIObservation(env, bounds=bounds)
    x, contact = ds.episode(0)
    encoder = wrapper.encoder.pi_encoder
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


def test_a_filter_nothing_matches_names_the_filter_and_the_values_present(dataset_dir):
    ds = RolloutDataset(dataset_dir.out)
    assert len(ds.filter(friction=(0.2, 0.5)).episodes) == len(ds.episodes) // 2
    with pytest.raises(
        ValueError, match=r"no episode matches friction=0\.5: the 12 episodes have friction 0\.2, 1\.0"
    ):
        ds.filter(friction=0.5)
    with pytest.raises(ValueError, match=r"gait in \('bound',\).*gait crawl, trot"):
        ds.filter(gait=("bound",))


def test_contact_state_bits_and_back():
    contacts = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 1, 1, 1]], bool)
    np.testing.assert_array_equal(contact_state(contacts), [8, 4, 2, 1, 15])
    np.testing.assert_array_equal(state_contacts(contact_state(contacts)), contacts)
    every = np.arange(16)
    np.testing.assert_array_equal(contact_state(state_contacts(every)), every)
    assert state_contacts([5], n_legs=3).tolist() == [[True, False, True]]  # a hexapod half: 3 legs, 3 bits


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
    # the feet of a blind gait slide more on mu = 0.2 than on 1.0 (about 4 times as much stance, here)
    slip = {(r["gait"], r["friction"]): r["slip_fraction"] for r in rows}
    assert all(slip[gait, 0.2] > 2 * slip[gait, 1.0] for gait in ("trot", "crawl"))
    rate = 1 / RolloutDataset(dataset_dir.out).meta.dt  # samples per second
    for r in rows:
        assert 0 < r["slip_events_per_foot_s"] <= rate / 2  # a slip and one sample without, at the most
        assert 0 < r["contact_changes_per_foot_s"] < rate  # every sample but the first, at the most


def test_statistics_keep_each_behaviour_apart(tmp_path, capsys):
    cfg = config(
        tmp_path, behaviours=("walk", "stand"), gaits=("trot",), terrains=("flat",), frictions=(1.0,)
    )
    collect(cfg, progress=False)
    rows = {r["behaviour"]: r for r in statistics(RolloutDataset(cfg.out))}
    assert set(rows) == {"walk", "stand"} and rows["stand"]["duty_factor_mean"] > 0.95
    assert rows["walk"]["duty_factor_mean"] < 0.8  # a trot lifts its feet: pooled, it read as a mix
    main(["stats", cfg.out])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("| behaviour, gait |") and lines[2].startswith("| stand, trot | 1.0 | ")


def test_contact_events_count_stance_slips_and_contact_changes_by_hand():
    # LF: down 3 samples (slipping twice in a row), up, down 2 (slipping once): 2 slip runs, 2 changes
    # RF: up, then down from the third sample, slipping until a speed not recorded (NaN): 1 run, 1 change
    contact = np.array([[1, 0], [1, 0], [1, 1], [0, 1], [1, 1], [1, 1]], dtype=bool)
    speed = np.array([[0.2, 0.9], [0.3, 0.9], [0.0, 0.5], [0.5, 0.5], [0.2, 0.5], [0.0, np.nan]])
    counts = {k: v.tolist() for k, v in contact_events(contact, speed).items()}
    assert counts == {"stance": [5, 4], "slip": [3, 3], "slip_events": [2, 1], "contact_changes": [2, 1]}
    assert contact_events(contact, speed, slip_speed=0.25)["slip_events"].tolist() == [1, 1]
    steady = contact_events(np.ones((4, 1), bool), np.zeros((4, 1)))
    assert steady["slip_events"].tolist() == steady["contact_changes"].tolist() == [0]


def test_statistics_of_data_without_foot_speeds_count_contact_changes_but_no_slip(tmp_path, capsys):
    contacts = np.tile([[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]], (10, 1)).astype(bool)
    steps = len(contacts)
    fields = {k: np.zeros((steps, n)) for k, n in (("q", 12), ("qd", 12), ("imu_acc", 3), ("imu_omega", 3),
                                                    ("p", 12), ("v", 12))}  # fmt: skip
    scipy.io.savemat(tmp_path / "walk.mat", {**fields, "contacts": contacts})
    import_mat([tmp_path / "walk.mat"], tmp_path / "imported", dt=0.01)
    (row,) = statistics(RolloutDataset(tmp_path / "imported"))
    assert np.isnan(row["slip_fraction"]) and np.isnan(row["slip_events_per_foot_s"])
    assert row["contact_changes_per_foot_s"] == pytest.approx((steps // 2 - 1) / (steps * 0.01))
    main(["stats", str(tmp_path / "imported")])
    assert capsys.readouterr().out.splitlines()[-1].endswith(" | 0.50 | - | - | 47.50 |")


@pytest.fixture
def damaged(dataset_dir, tmp_path):
    """A copy of the dataset whose shard 1 is cut after 2000 bytes."""
    cfg = config(tmp_path)
    shutil.copytree(dataset_dir.out, cfg.out)
    victim = cfg.shard_path(1)
    victim.write_bytes(victim.read_bytes()[:2000])
    return cfg


def test_every_reader_refuses_a_damaged_shard_naming_it(damaged, capsys):
    victim = str(damaged.shard_path(1))
    for read in (lambda: RolloutDataset(damaged.out), lambda: check_shard(damaged.shard_path(1))):
        with pytest.raises(ValueError, match="truncated or corrupt") as err:
            read()
        assert str(err.value).count(victim) == 1
    with pytest.raises(SystemExit) as exit_:
        main(["stats", damaged.out])  # one error line, never a table of the other shards
    out, err = capsys.readouterr()
    assert exit_.value.code == 2 and "| gait |" not in out
    assert re.search(r"pi-gym: error: .*shard-00001\.h5: not a readable HDF5 file", err)


def test_a_shard_with_bytes_flipped_anywhere_is_read_or_refused_naming_it_never_a_traceback(
    dataset_dir, tmp_path
):
    cfg = config(tmp_path)
    shutil.copytree(dataset_dir.out, cfg.out)
    victim = cfg.shard_path(1)
    raw = victim.read_bytes()
    refused = 0
    for start in range(0, len(raw) - 4000, len(raw) // 12):  # the header, the index, the arrays
        flipped = bytes(b ^ 0xFF for b in raw[start : start + 4000])
        victim.write_bytes(raw[:start] + flipped + raw[start + 4000 :])
        for read in (lambda: RolloutDataset(cfg.out), lambda: check_shard(victim)):
            try:
                read()
            except ShardError as err:
                assert str(err).startswith(str(victim)) and "\n" not in str(err)
                refused += 1
    assert refused >= 4  # many places hold structure that the readers need


def test_files_named_like_shards_are_never_read_as_one_nor_deleted(dataset_dir, tmp_path):
    cfg = config(tmp_path)
    shutil.copytree(dataset_dir.out, cfg.out)
    shutil.copy(cfg.shard_path(0), Path(cfg.out) / "shard-backup.h5")  # a user's copy: not a shard name
    assert len(RolloutDataset(cfg.out).episodes) == len(RolloutDataset(dataset_dir.out).episodes)
    foreign = cfg.shard_path(7)
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "someone else's"
    with pytest.raises(ValueError, match=r"shard-00007\.h5: not a pi-gym rollout shard"):
        collect(cfg, progress=False)
    assert foreign.is_file()  # refused, not collected over


def test_a_shard_of_another_format_version_is_refused_naming_both_versions(dataset_dir, tmp_path):
    cfg = config(tmp_path)
    (tmp_path / "data").mkdir()
    old = cfg.shard_path(0)
    old.write_bytes(dataset_dir.shard_path(0).read_bytes())
    with h5py.File(old, "a") as f:
        f.attrs["format_version"] = 1
    message = rf"{old}: shard of format version 1; this pi-gym reads format version {FORMAT_VERSION}"
    with pytest.raises(ValueError, match=message):
        RolloutDataset(cfg.out)
    with pytest.raises(ValueError, match=message):
        collect(cfg, progress=False)  # never deletes it
    assert old.exists()


def test_a_version_1_dataset_is_upgraded_in_place_and_reads_the_same(dataset_dir, tmp_path):
    cfg = config(tmp_path)
    shutil.copytree(dataset_dir.out, cfg.out)
    for path in sorted(Path(cfg.out).glob("shard-*.h5")):  # as pi-gym wrote them before version 2
        with h5py.File(path, "a") as f:
            collection = json.loads(f.attrs["collection"])
            morphology = Morphology.from_dict(json.loads(f.attrs["morphology"]))
            for name in ("collection", "morphology", "controller", "source"):
                del f.attrs[name]
            f.attrs.update(
                {
                    "format_version": 1,
                    "config": json.dumps({k: v for k, v in collection.items() if "controller" not in k}),
                    "legs": json.dumps([[leg.name, list(leg.cell)] for leg in morphology.legs]),
                    "grid": json.dumps(list(morphology.grid)),
                }
            )
    with pytest.raises(ValueError, match=r"format version 1; .* upgrade its directory in place with"):
        RolloutDataset(cfg.out)
    assert len(upgrade(cfg.out)) == len(list(Path(cfg.out).glob("shard-*.h5"))) and upgrade(cfg.out) == []
    old, new = RolloutDataset(dataset_dir.out), RolloutDataset(cfg.out)
    assert (
        new.meta.controller == "reference" and new.meta.morphology.placement == old.meta.morphology.placement
    )
    assert [e.attrs for e in new.episodes] == [e.attrs for e in old.episodes]
    np.testing.assert_array_equal(new.raw_windows()[0], old.raw_windows()[0])
    assert collect(cfg, progress=False)["resumed"] == len(list(Path(cfg.out).glob("shard-*.h5")))


def test_write_shard_checks_every_episode(dataset_dir, tmp_path):
    meta, (info, *_) = read_index(dataset_dir.shard_path(0))
    episode = {**read_episode(info), "attrs": info.attrs}
    write_shard(tmp_path / "shard-00000.h5", [episode], meta)
    assert check_shard(tmp_path / "shard-00000.h5") == (meta, info.steps)
    with pytest.raises(ValueError, match=r"episode 1 lacks \['foot_speed'\]"):
        write_shard(
            tmp_path / "bad.h5", [episode, {k: v for k, v in episode.items() if k != "foot_speed"}], meta
        )
    with pytest.raises(ValueError, match=f"episode 0: steps {info.steps} and field lengths"):
        write_shard(tmp_path / "bad.h5", [{**episode, "contact": episode["contact"][:-1]}], meta)
    assert not list(tmp_path.glob("bad.h5*"))  # nothing written


def test_decimate_keeps_every_nth_sample_as_a_slower_collection_would(dataset_dir, tmp_path):
    src = RolloutDataset(dataset_dir.out)
    written = decimate(dataset_dir.out, tmp_path / "slow", 3)
    assert [p.name for p in written] == [p.name for p in sorted(Path(dataset_dir.out).glob("shard-*.h5"))]
    slow = RolloutDataset(tmp_path / "slow")
    assert slow.meta.dt == pytest.approx(3 * src.meta.dt) and slow.meta.source.endswith("one sample in 3")
    assert slow.meta.collection == src.meta.collection and slow.meta.layout == src.meta.layout
    for fast, decimated in zip(src.episodes, slow.episodes, strict=True):
        a, b = read_episode(fast), read_episode(decimated)
        for name in a:  # 50 steps of 20 ms -> samples 2, 5, ..., 47 (16 of 60 ms, the last of each three)
            np.testing.assert_array_equal(b[name], a[name][2::3], err_msg=name)
        assert decimated.steps == len(b["signals"]) == fast.steps // 3
        assert decimated.attrs["dt"] == pytest.approx(3 * fast.attrs["dt"])
    with pytest.raises(ValueError, match=r"already holds shards"):
        decimate(dataset_dir.out, tmp_path / "slow", 2)
    for bad in (1, 2.0, True):
        with pytest.raises(ValueError, match=rf"every is the integer .* \(>= 2\), got {bad!r}"):
            decimate(dataset_dir.out, tmp_path / "bad", bad)
    with pytest.raises(ValueError, match=r"dataset directory .*bad does not exist"):
        decimate(tmp_path / "bad", tmp_path / "bad2", 2)


def test_missing_or_empty_dataset_directory(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        RolloutDataset(tmp_path / "nothing")
    with pytest.raises(ValueError, match=r"no shard-NNNNN\.h5 files in"):
        RolloutDataset(tmp_path)


def test_stats_and_collect_never_import_torch(dataset_dir, tmp_path):
    code = (
        "import sys\n"
        "from pi_gym.cli import main\n"
        "main(['collect', '--robot', 'go1', '--samples', '20', '--seconds', '0.4',"
        f" '--out', {str(tmp_path)!r}])\n"
        f"main(['stats', {dataset_dir.out!r}])\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "assert 'pi_gym.contact' not in sys.modules, 'pi_gym.datasets imports pi_gym.contact'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "20 samples in 1 shards" in result.stdout and "| trot | 0.2 |" in result.stdout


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
    assert ds.meta.collection is None and ds.meta.source.startswith("Lin et al. 2021")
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
    with pytest.raises(ValueError, match=r"imported holds shards already: import into an empty directory"):
        import_mat([tmp_path / "air_walk.mat"], tmp_path / "imported")
    scipy.io.savemat(tmp_path / "three.mat", {**original, "q": original["q"][:, :3]})  # one leg's joints
    with pytest.raises(ValueError, match=r"three\.mat: field 'q' has shape \(\d+, 3\), expected \(\d+, 12\)"):
        import_mat([tmp_path / "three.mat"], tmp_path / "other")


def test_mat_missing_field_is_named(tmp_path):
    scipy.io.savemat(tmp_path / "bad.mat", {"q": np.zeros((5, 12))})
    with pytest.raises(ValueError, match=r"bad.mat: missing fields \['qd'"):
        import_mat([tmp_path / "bad.mat"], tmp_path / "out")
