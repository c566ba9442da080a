"""Data for contact heads beyond walking: the behaviour mix of ``pi-gym collect`` and training on it."""

from __future__ import annotations

import numpy as np
import pytest

from pi_gym import DEFAULT_SIGNALS
from pi_gym.cli import main
from pi_gym.contact import TrainConfig, train_contact
from pi_gym.contact.windows import load_splits
from pi_gym.datasets import CollectConfig, RolloutDataset, collect
from pi_gym.datasets.behaviours import BEHAVIOURS, Behaviour, Pusher, get_behaviour
from pi_gym.envs import LocomotionEnv
from pi_gym.envs.mpc import MPCController


@pytest.fixture(scope="module")
def mix_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("mix") / "go1"
    main([
        "collect", "--robot", "go1", "--controller", "reference", "--behaviour", "walk,step,stand,perturb",
        "--samples", "400", "--seconds", "2", "--episodes-per-shard", "4", "--out", str(out),
    ])  # fmt: skip
    return out


def test_behaviours_take_turns_through_the_grid_and_are_recorded(mix_dir):
    ds = RolloutDataset(mix_dir, 10)
    assert [e.attrs["behaviour"] for e in ds.episodes] == ["walk", "step", "stand", "perturb"]
    assert ds.meta.collection["behaviours"] == ["walk", "step", "stand", "perturb"]
    for e in ds.episodes[1:]:
        assert e.attrs["command"] == [0.0, 0.0, 0.0]
    contact = {e.attrs["behaviour"]: ds.episode(i)[1][10:] for i, e in enumerate(ds.episodes)}
    # standing: every foot down; stepping in place: every foot lifts, in its turn
    assert contact["stand"].mean() > 0.98
    assert (contact["step"].mean(0) < 0.9).all() and (contact["step"].mean(0) > 0.2).all()
    clean = {
        e.attrs["behaviour"]: ds.read(i, ["clean_signals"])["clean_signals"]
        for i, e in enumerate(ds.episodes)
    }
    joints = ds.file_layout.slices()["joint_pos"]
    # small random joint motions: the joints move several times more than while standing
    motion = {b: np.diff(clean[b][10:, joints], axis=0).std() for b in ("stand", "perturb")}
    assert motion["perturb"] > 3 * motion["stand"]


def test_a_push_moves_the_base_along_its_force_for_its_duration():
    push = Behaviour("push", walks=False, command=(0.0, 0.0, 0.0), push=0.3, push_rate=50.0)
    velocities, forces = [], []
    for pushed in (False, True):
        env = LocomotionEnv("go1", command=(0.0, 0.0, 0.0), **MPCController.env_kwargs)
        env.reset(seed=0)
        pusher = Pusher(env, push if pushed else get_behaviour("stand"), np.random.default_rng(0))
        for _ in range(5):
            pusher.step()
            forces.append(env.data.xfrc_applied[env.base_body].copy())
            env.step(push.action(env, np.random.default_rng(1)))
        velocities.append(env.data.qvel[:2].copy())
    force, weight = forces[5][:2], env.model.body_mass.sum() * 9.81
    assert not np.any(forces[:5]) and 0.09 * weight <= np.linalg.norm(force) <= 0.3 * weight
    assert all(np.array_equal(f, forces[5]) for f in forces[5:])  # held 0.1 s = 5 steps of 20 ms
    # the push alone changes the base velocity along the force, by at most its impulse over the mass
    dv = velocities[1] - velocities[0]
    impulse = np.linalg.norm(force) * 5 * env.dt / env.model.body_mass.sum()
    assert dv @ force / (np.linalg.norm(dv) * np.linalg.norm(force)) > 0.9
    assert 0.2 * impulse < np.linalg.norm(dv) < 1.1 * impulse
    pusher.left, pusher.peak = 0, 0.0
    pusher.step()
    assert not env.data.xfrc_applied.any()  # the push ends


def test_a_perturbed_pose_holds_each_joint_offset_20_ms_at_any_rate(monkeypatch, tmp_path):
    perturb = get_behaviour("perturb")
    assert [perturb.hold_steps(LocomotionEnv("go1", control_dt=dt)) for dt in (0.02, 0.01, 0.004, 0.026)] == [
        1,
        2,
        5,
        1,
    ]
    drawn, action = [], Behaviour.action

    def counted(self, env, rng):
        drawn.append(env.dt)
        return action(self, env, rng)

    monkeypatch.setattr(Behaviour, "action", counted)
    for dt in (0.02, 0.01):  # one second of perturbed standing: 50 offsets at either rate
        collect(CollectConfig("go1", controller="reference", behaviours=("perturb",), seconds=1.0, samples=1,
                              control_dt=dt, out=str(tmp_path / str(dt))), progress=False)  # fmt: skip
    assert drawn.count(0.02) == drawn.count(0.01) == 50


def test_standing_holds_the_pose_under_both_action_types():
    for kwargs in ({}, MPCController.env_kwargs):
        env = LocomotionEnv("go1", command=(0.0, 0.0, 0.0), **kwargs)
        env.reset(seed=1)
        stand, rng = get_behaviour("stand"), np.random.default_rng(0)
        for _ in range(50):
            _, _, terminated, _, info = env.step(stand.action(env, rng))
            assert not terminated
        assert info["contact"].all()
        # PD without gravity feedforward sags a little under the weight, and holds
        assert abs(env.data.qpos[2] - env.standing_height) < 0.1 * env.standing_height
        assert np.abs(env.data.qpos[7:] - env.standing_q).max() < 0.2


def test_a_dataset_reads_its_clean_signals_on_request(mix_dir):
    noisy = RolloutDataset(mix_dir, 10)
    clean = noisy.reading(clean=True)
    raw = clean.read(0, ["clean_signals"])["clean_signals"]
    assert np.array_equal(clean.episode(0)[0], raw) and not np.array_equal(noisy.episode(0)[0], raw)
    with pytest.raises(ValueError, match=r"readings must be some of \('noisy', 'clean'\), got \('raw',\)"):
        TrainConfig(data=("d",), readings=("raw",))


def test_bad_behaviours_name_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown behaviour 'dance'; choose from \['walk', 'step'"):
        CollectConfig("go1", behaviours=("walk", "dance"))
    with pytest.raises(ValueError, match="at least one terrain, gait, friction and behaviour"):
        CollectConfig("go1", behaviours=())
    assert list(BEHAVIOURS) == ["walk", "step", "stand", "perturb"]


def test_walking_episodes_are_those_of_a_dataset_collected_before_behaviours(tmp_path):
    settings = {"samples": 200, "seconds": 1.0, "controller": "reference", "episodes_per_shard": 2}
    walk = CollectConfig("go1", out=str(tmp_path / "walk"), **settings)
    mixed = CollectConfig("go1", out=str(tmp_path / "mixed"), behaviours=("walk", "stand"), **settings)
    for config in (walk, mixed):
        collect(config, progress=False, log=lambda _: None)
    a, b = RolloutDataset(walk.out), RolloutDataset(mixed.out)
    assert np.array_equal(a.episode(0)[0], b.episode(0)[0])  # episode 0 walks in both
    assert b.episodes[1].attrs["behaviour"] == "stand" and a.episodes[1].attrs["behaviour"] == "walk"


def test_training_joins_directories_of_one_robot_and_takes_the_reset_windows(mix_dir, tmp_path):
    walk = tmp_path / "walk"
    collect(
        CollectConfig("go1", samples=800, seconds=2.0, episodes_per_shard=4, controller="reference",
                      seed=50, out=str(walk)),
        progress=False, log=lambda _: None,
    )  # fmt: skip
    config = TrainConfig(
        data=(str(walk), str(mix_dir)), model="light_cnn", stride=20, data_strides=(20, 7), reset_steps=10,
        epochs=1, lr=1e-3, split=(0.5, 0.25, 0.25), readings=("noisy", "clean"), model_config={"channels": 8},
    )  # fmt: skip
    card = train_contact(config, tmp_path / "head", progress=False, log=lambda _: None)
    assert card.robots == ("go1",) and len(card.dataset.commands) == 2
    assert "--behaviour walk,step,stand,perturb" in card.dataset.commands[1]
    assert card.dataset.controllers == ("reference",)
    assert card.dataset.behaviours == ("perturb", "stand", "step", "walk")
    assert card.training.config.reset_steps == 10 and card.model.config["channels"] == 8
    # the card holds the one command that reruns the training
    command = card.training.command
    assert command.startswith(f"pi-gym train-contact --data {walk},{mix_dir} --model light_cnn ")
    assert "--data-strides 20,7 --reset-steps 10 --readings noisy,clean --epochs 1" in command
    assert """--model-config '{"channels": 8}'""" in command and command.endswith(
        f"--out {tmp_path / 'head'}"
    )
    # each directory split on its own, half its episodes training; windows end at 0..9 and 9, 29, ...
    ends = RolloutDataset(walk, 10).window_ends(100, stride=20, reset_steps=10)
    assert list(ends) == [*range(10), 29, 49, 69, 89]
    train = [load_splits(d, 10, DEFAULT_SIGNALS, None, config.split, 0)["train"] for d in config.data]
    windows = sum(
        len(d.window_ends(e.steps, None, stride, 10))
        for d, stride in zip(train, config.data_strides, strict=True)
        for e in d.episodes
    )  # every directory at its own stride
    assert card.training.train_windows == 2 * windows >= 2 * 8 * 10  # each window noisy and clean
    with pytest.raises(ValueError, match=r"one stride >= 1 per data directory \(2\), got \(20,\)"):
        TrainConfig(data=config.data, data_strides=(20,))
    with pytest.raises(ValueError, match="model_config of light_cnn: unexpected keyword argument 'width'"):
        TrainConfig(data=config.data, model="light_cnn", model_config={"width": 8})
