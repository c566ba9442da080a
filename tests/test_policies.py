"""SB3 policies on PIs: the extractor's tiles and shapes, PPO and SAC, vector envs, saved runs."""

from __future__ import annotations

import io
import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import SubprocVecEnv

import pi_gym
from pi_gym import PIObservation
from pi_gym.cli import main
from pi_gym.contact import load_model, pretrained_names
from pi_gym.datasets import pi_tiles, tile_names
from pi_gym.policies import ENCODERS, PIExtractor, PIPolicy, PISACPolicy
from pi_gym.policies.ablations import ShuffledTiles
from pi_gym.policies.train import (
    OBS_MODES,
    RunConfig,
    TrainingProgress,
    _vec_normalize,
    evaluate,
    fitted_kwargs,
    load_agent,
    lstm_policy,
    make_env,
    train,
)
from pi_gym.sb3 import make_sb3_vec_env
from pi_gym.wrappers import BatchEncoder

SHORT = {"max_episode_steps": 50}


def test_extractor_cuts_each_image_into_the_tiles_of_its_grid():
    env = PIObservation(gym.make("Ant-v5"), include_proprio=True)
    obs, _ = env.reset(seed=0)
    extractor = PIExtractor(env.observation_space)
    tiles = extractor._tiles({k: torch.as_tensor(v[None]).float() for k, v in obs.items()})[0].numpy()
    expected = pi_tiles(obs, env.layout)  # in the layout's signal order; the extractor goes by key
    start = 0
    for key in extractor.image_keys:
        n = int(np.prod(extractor.grids[key]))
        signal_tiles = [i for i, name in enumerate(tile_names(env.layout)) if name.split("/")[0] == key]
        assert np.array_equal(tiles[start : start + n], expected[signal_tiles])
        start += n
    assert extractor.vector_keys == ["proprio"]
    assert extractor.features_dim == 256 + 64
    features = extractor({k: torch.as_tensor(v[None]).float() for k, v in obs.items()})
    assert features.shape == (1, 320)
    env.close()


def test_patch_encoder_embeds_every_tile_alone_and_fuses_them_in_tile_order():
    env = PIObservation(gym.make("Ant-v5"))
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    extractor = PIExtractor(env.observation_space)
    encoder = extractor.tiles
    batch = {k: torch.as_tensor(v[None]).float() / 255 for k, v in obs.items()}
    tiles = extractor._tiles(batch)[0]  # (18, 3, 20, 20), the tile order of the concat encoder
    per_tile = torch.relu(encoder.embed(tiles))  # each tile on its own: (18, C, 4, 4), patches of 5 x 5
    assert per_tile.shape[2:] == (4, 4)
    stacked = per_tile.permute(2, 3, 0, 1).reshape(1, 16, -1)  # at each patch position, tile after tile
    assert torch.allclose(encoder(batch), encoder.fusion(stacked), atol=1e-6)
    assert extractor(batch).shape == (1, 256)
    # PIPolicy hands the extractor raw pixel values and lets it scale them: the same features
    pixels = {k: v * 255 for k, v in batch.items()}
    for encoder_name in ENCODERS:
        scaled = PIExtractor(env.observation_space, encoder=encoder_name, image_scale=1 / 255)
        plain = PIExtractor(env.observation_space, encoder=encoder_name)
        plain.load_state_dict(scaled.state_dict())
        assert torch.allclose(scaled(pixels), plain(batch), atol=1e-5)
    env.close()


def test_leg_grids_without_a_trunk_image_are_cut_into_tiles_of_the_side_given():
    legs = pi_gym.make("Ant-v5", signals=("joint_pos", "joint_vel")).observation_space  # two 2 x 2 grids
    with pytest.raises(
        ValueError, match=r"leg grids \['joint_pos', 'joint_vel'\] come without a trunk image"
    ):
        PIExtractor(legs)  # the smallest side, 40, would make each grid one tile
    with pytest.raises(ValueError, match=r"a PI tile's side is an integer >= 4 \(2 \* window\), got 0"):
        PIExtractor(legs, tile=0)
    extractor = PIExtractor(legs, tile=20)
    assert extractor.side == 20 and extractor.grids == {"joint_pos": (2, 2), "joint_vel": (2, 2)}
    assert ShuffledTiles(make_sb3_vec_env("Ant-v5", 1, signals=("joint_pos",)), tile=20).grids == {
        "joint_pos": (2, 2)
    }


def test_extractor_errors_name_the_key_and_shape():
    image = spaces.Box(0, 255, (3, 20, 20), np.uint8)
    with pytest.raises(ValueError, match="'flags' is MultiBinary"):
        PIExtractor(spaces.Dict({"a": image, "flags": spaces.MultiBinary(3)}))
    with pytest.raises(ValueError, match=r"'b' of shape \(3, 30, 30\) is no grid of 20 x 20"):
        PIExtractor(spaces.Dict({"a": image, "b": spaces.Box(0, 255, (3, 30, 30), np.uint8)}))
    with pytest.raises(ValueError, match=r"channel-first \(3, H, W\), got shape \(20, 20, 3\)"):
        PIExtractor(spaces.Dict({"a": spaces.Box(0, 255, (20, 20, 3), np.uint8)}))
    with pytest.raises(ValueError, match="Dict observation space"):
        PIExtractor(image)
    with pytest.raises(ValueError, match=r"dtype float32 \(a VecNormalize normalizes images too unless"):
        PIExtractor(spaces.Dict({"a": spaces.Box(-5, 5, (3, 20, 20), np.float32)}))
    with pytest.raises(ValueError, match=r"encoder must be one of \['patch', 'concat'\], got 'resnet'"):
        PIExtractor(spaces.Dict({"a": image}), encoder="resnet")
    with pytest.raises(ValueError, match="tile side 20 must be a multiple of patch, got patch=3"):
        PIExtractor(spaces.Dict({"a": image}), patch=3)


def test_ppo_learns_saves_and_reloads_on_the_batched_pi_vec_env(tmp_path):
    venv = make_sb3_vec_env("Ant-v5", 2, env_kwargs=SHORT)
    agent = PPO(PIPolicy, venv, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    before = [p.detach().clone() for p in agent.policy.parameters()]
    agent.learn(64)
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.policy.parameters(), strict=True))
    obs = venv.reset()
    actions, _ = agent.predict(obs, deterministic=True)
    agent.save(tmp_path / "ppo.zip")
    again = PPO.load(tmp_path / "ppo.zip", env=venv)
    assert np.allclose(again.predict(obs, deterministic=True)[0], actions)
    venv.close()


def _parameters(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_sac_and_multi_input_policy_take_the_extractor():
    venv = make_sb3_vec_env("Ant-v5", 1, env_kwargs=SHORT)
    sac = SAC("PIPolicy", venv, buffer_size=200, learning_starts=10, batch_size=16, seed=0)
    assert isinstance(sac.policy, PISACPolicy)
    extractors = (sac.actor.features_extractor, sac.critic.features_extractor)
    assert all(isinstance(e, PIExtractor) for e in extractors)
    before = _parameters(sac.actor)
    sac.learn(20)
    assert any(not torch.equal(a, b) for a, b in zip(before, _parameters(sac.actor), strict=True))

    ppo = PPO("MultiInputPolicy", venv, n_steps=16, batch_size=16, n_epochs=1,
              policy_kwargs={"features_extractor_class": PIExtractor})  # fmt: skip
    extractor = ppo.policy.features_extractor
    assert isinstance(extractor, PIExtractor)
    before = _parameters(extractor)
    ppo.learn(16)
    assert any(not torch.equal(a, b) for a, b in zip(before, _parameters(extractor), strict=True))
    venv.close()


def test_subprocess_workers_extract_and_the_main_process_encodes():
    venv = make_sb3_vec_env("Ant-v5", 2, vec_env_cls=SubprocVecEnv, env_kwargs=SHORT, include_proprio=True)
    workers = venv.venv
    assert workers.observation_space == spaces.Box(-np.inf, np.inf, (venv.layout.size,), np.float64)
    assert all(workers.env_method("has_wrapper_attr", "layout"))  # the workers extract ...
    assert not any(workers.env_method("has_wrapper_attr", "encoder"))  # ... and hold no encoder
    obs = venv.reset()
    here = BatchEncoder(workers.observation_space, venv.layout, venv.bounds, 2).reset(obs["proprio"])
    for signal, image in here.items():  # the images are this process's encoding of the workers' samples
        np.testing.assert_array_equal(obs[signal], image)
    PPO("PIPolicy", venv, n_steps=16, batch_size=32, n_epochs=1).learn(32)
    venv.close()


@pytest.mark.parametrize("name", pretrained_names())
def test_extractor_starts_from_a_pretrained_head(name):
    model, card = load_model(name)
    env = PIObservation(gym.make("Ant-v5"))
    kind = card.model.kind
    if kind != "concat_cnn":  # LightCNN heads (b2, quadrupeds, ...) and the MLPs: no such encoder
        with pytest.raises(ValueError, match=f"from a ConcatCNN contact head; '{name}' is a {kind}"):
            PIExtractor(env.observation_space, contact_head=name)
        return
    extractor = PIExtractor(env.observation_space, contact_head=name)
    for a, b in zip(extractor.tiles.encoder.parameters(), model.encoder.parameters(), strict=True):
        assert torch.equal(a, b)
    env.close()


def test_train_command_writes_a_run_that_evaluate_reloads_with_progress(tmp_path, capsys):
    out = tmp_path / "run"
    main([
        "train", "--env", "Ant-v5", "--obs", "pi", "--timesteps", "64", "--n-envs", "2", "--out", str(out),
        "--env-kwargs", json.dumps(SHORT), "--eval-freq", "32", "--eval-episodes", "1",
        "--algo-kwargs", json.dumps({"n_steps": 32, "batch_size": 32, "n_epochs": 1}),
    ])  # fmt: skip
    assert {"run.json", "model.zip", "evaluations.json", "tensorboard"} <= {p.name for p in out.iterdir()}
    record = json.loads((out / "run.json").read_text())
    assert record["trained_steps"] == 64 and record["final"]["episodes"] == 50
    assert record["segments"][0]["commit"] is not None and record["parameters"] > 0
    err = capsys.readouterr().err
    assert "update 2/2" in err  # the bar moves during the gradient updates
    assert "final evaluation (50 episodes)" in err  # and says what it waits for at the end
    main(["evaluate", str(out), "--episodes", "2"])
    captured = capsys.readouterr()
    result = json.loads(captured.out.strip().splitlines()[-1])
    assert result["episodes"] == 2 and np.isfinite(result["return"])
    assert "evaluate (2 episodes)" in captured.err


def test_ppo_rollouts_are_fitted_to_a_small_budget_or_rounded_up_with_a_note():
    kwargs, trained, note = fitted_kwargs(RunConfig("Ant-v5", timesteps=2048, n_envs=8))
    assert kwargs == {"n_steps": 256, "batch_size": 64} and trained == 2048 and note is None
    kwargs, trained, note = fitted_kwargs(RunConfig("Ant-v5", timesteps=10_000, n_envs=4))
    assert kwargs == {} and trained == 16_384
    assert note == (
        "PPO trains whole rollouts of n_steps x n_envs = 2048 x 4 = 8192 steps: training 16384 steps for the "
        "10000 asked"
    )
    assert fitted_kwargs(RunConfig("Ant-v5", timesteps=100, n_envs=1, algo="sac"))[1] == 100
    with pytest.raises(
        ValueError, match=r"obs must be one of raw, proprio, proprio-stack, tcn, .*; got 'rgb'"
    ):
        RunConfig("Ant-v5", obs="rgb")
    with pytest.raises(ValueError, match=r"algo_kwargs of ppo: unexpected keyword argument 'bogus'"):
        RunConfig("Ant-v5", algo_kwargs={"bogus": 1})
    for obs in ("lstm", "tcn"):
        with pytest.raises(ValueError, match=rf"obs '{obs}' has an actor-critic policy .*: give algo 'ppo'"):
            RunConfig("Ant-v5", obs=obs, algo="sac")
    with pytest.raises(ValueError, match=r"must be >= 1, got \{'eval_freq': 0, 'checkpoint_freq': -1\}$"):
        RunConfig("Ant-v5", eval_freq=0, checkpoint_freq=-1)
    with pytest.raises(ValueError, match=r"window must be at least 3 steps .*, got 2$"):
        RunConfig("Ant-v5", window=2)
    assert set(OBS_MODES) == {
        "raw", "proprio", "proprio-stack", "tcn", "lstm", "pi", "pi+proprio", "pi+raw", "pi+contact",
        "pi-shuffled",
    }  # fmt: skip


@pytest.mark.parametrize(("obs", "size"), [("raw", 105), ("proprio", 54), ("proprio-stack", 540)])
def test_vector_runs_use_sb3_mlp_policies_on_normalized_observations(obs, size, tmp_path):
    config = RunConfig(
        "Ant-v5", obs=obs, timesteps=64, n_envs=2, env_kwargs=SHORT, eval_freq=10_000, eval_episodes=1,
        algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    )  # fmt: skip
    train(config, tmp_path, progress=False)
    agent, _, env = load_agent(tmp_path)
    assert agent.observation_space.shape == (size,)
    # the evaluation env carries the statistics the run learned, frozen
    saved = json.loads((tmp_path / "normalization.json").read_text())["obs_rms"]
    norm = _vec_normalize(env)
    assert not norm.training and np.allclose(norm.obs_rms.mean, saved["mean"]) and norm.obs_rms.count > 1
    assert np.isfinite(evaluate(tmp_path, episodes=1, progress=False)["return"])
    env.close()


def test_a_checkpoint_loads_with_the_normalization_statistics_of_its_own_step(tmp_path, capsys):
    config = RunConfig(
        "Ant-v5", obs="proprio", timesteps=128, n_envs=2, env_kwargs=SHORT, eval_freq=10_000, eval_episodes=1,
        checkpoint_freq=64, algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    )  # fmt: skip
    train(config, tmp_path, progress=False)
    early = json.loads((tmp_path / "checkpoints/rl_model_normalization_64_steps.json").read_text())
    final = json.loads((tmp_path / "normalization.json").read_text())
    assert early["obs_rms"]["count"] < final["obs_rms"]["count"]  # statistics of step 64, not of the end
    agent, _, env = load_agent(tmp_path, checkpoint=64)
    assert np.allclose(_vec_normalize(env).obs_rms.mean, early["obs_rms"]["mean"])
    with zipfile.ZipFile(tmp_path / "checkpoints/rl_model_64_steps.zip") as archive:
        saved = torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)
    final_agent, _, final_env = load_agent(tmp_path)
    weights = {k: v for k, v in agent.policy.state_dict().items() if k in saved}
    assert weights.keys() == saved.keys() and all(torch.equal(v, saved[k]) for k, v in weights.items())
    assert not torch.equal(weights["action_net.weight"], final_agent.policy.state_dict()["action_net.weight"])
    env.close()
    final_env.close()
    main(["evaluate", str(tmp_path), "--episodes", "1", "--checkpoint", "64", "--no-progress"])
    assert np.isfinite(json.loads(capsys.readouterr().out.splitlines()[-1])["return"])
    with pytest.raises(SystemExit):
        main(["evaluate", str(tmp_path), "--checkpoint", "100"])
    assert capsys.readouterr().err.endswith(
        "has no checkpoint of step 100 with its normalization statistics; it has 64, 128\n"
    )
    # a run that has not finished (no run.json) loads its checkpoints with its resume point's config
    (tmp_path / "run.json").unlink()
    (tmp_path / "checkpoints/rl_model_normalization_128_steps.json").unlink()  # as an older version's
    agent, config, env = load_agent(tmp_path, checkpoint=64)
    assert config.obs == "proprio" and torch.equal(agent.policy.state_dict()["action_net.weight"],
                                                   saved["action_net.weight"])  # fmt: skip
    env.close()
    with pytest.raises(ValueError, match=r"has no checkpoint of step 128 .*; it has 64$"):
        load_agent(tmp_path, checkpoint=128)


def test_pi_raw_runs_read_the_pis_beside_the_env_s_own_normalized_observation(tmp_path):
    config = RunConfig(
        "Ant-v5", obs="pi+raw", timesteps=64, n_envs=2, env_kwargs=SHORT, eval_freq=10_000, eval_episodes=1,
        algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    )  # fmt: skip
    train(config, tmp_path, progress=False)
    agent, _, env = load_agent(tmp_path)
    space = agent.observation_space
    assert space["observation"].shape == (105,) and space["joint_pos"].shape == (3, 40, 40)
    assert isinstance(agent.policy, PIPolicy) and "proprio" not in space.spaces
    assert _vec_normalize(env).norm_obs_keys == ["observation"]  # the vector is normalized, the images not
    env.close()
    with pytest.raises(
        ValueError,
        match=r"obs 'pi\+raw' .* pi_gym/B2-v0's is a Dict of \['command', 'last_action', 'proprio'\]",
    ):
        make_env(RunConfig("pi_gym/B2-v0", obs="pi+raw"), 1, 0)


def test_a_sac_run_reloads_and_scores_its_final_evaluation_again(tmp_path):
    config = RunConfig(
        "Ant-v5", algo="sac", obs="proprio", timesteps=64, n_envs=1, env_kwargs=SHORT, eval_freq=10_000,
        eval_episodes=1, final_episodes=2,
        algo_kwargs={"learning_starts": 32, "batch_size": 16, "buffer_size": 500},
    )  # fmt: skip
    record = train(config, tmp_path, progress=False)
    again = evaluate(tmp_path, episodes=2, progress=False)  # SAC's pickled train_freq is not read
    assert again["return"] == pytest.approx(record["final"]["return"])


def test_the_progress_bar_counts_the_gradient_steps_of_ppo_and_recurrent_ppo_updates():
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.env_util import make_vec_env

    for algo, policy in ((PPO, "MlpPolicy"), (RecurrentPPO, "MlpLstmPolicy")):
        progress = TrainingProgress()
        env = make_vec_env("Ant-v5", 1)
        algo(policy, env, n_steps=64, batch_size=32, n_epochs=2).learn(64, callback=progress)
        assert progress.updates == 4 and progress.done == 4, algo  # 2 epochs x 2 minibatches
        assert progress.bar.desc.startswith("update 4/4")
        env.close()


def test_loading_refuses_a_directory_that_is_not_a_run(tmp_path):
    with pytest.raises(ValueError, match="not a pi-gym training run"):
        load_agent(tmp_path)


def test_a_stopped_ppo_run_resumes_from_its_last_resume_point(tmp_path, stopping_ant):
    config = RunConfig(
        "test/StoppingAnt-v0", obs="raw", timesteps=1024, n_envs=4, env_kwargs=SHORT, eval_freq=10**6,
        eval_episodes=1, checkpoint_freq=256, algo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    )  # fmt: skip
    stopping_ant.stop_at = 300  # in the second rollout, after the point saved at step 256
    with pytest.raises(RuntimeError, match="stopped"):
        train(config, tmp_path, progress=False)
    state = json.loads((tmp_path / "resume" / "state.json").read_text())
    assert state["num_timesteps"] == 256 and not (tmp_path / "run.json").exists()
    stopping_ant.stop_at = None
    saved = json.loads((tmp_path / "resume" / "state.json").read_text())
    trained_by = saved["segments"][0]
    (tmp_path / "resume" / "state.json").write_text(
        json.dumps({**saved, "segments": [{**trained_by, "commit": "0" * 40}]})
    )
    with pytest.raises(
        ValueError, match=f"trained by commit {'0' * 40} .* this code is {trained_by['commit']}"
    ):
        train(config, tmp_path, progress=False, resume=True)
    (tmp_path / "resume" / "state.json").write_text(json.dumps(saved))
    logged: list[str] = []
    record = train(config, tmp_path, progress=False, log=logged.append, resume=True)
    assert [s["from_step"] for s in record["segments"]] == [0, 256] and record["trained_steps"] == 1024
    assert logged == [f"resuming {tmp_path} at step 256 of 1024"]
    assert record["seconds"] > state["seconds"] > 0
    # the normalization statistics went on from the saved ones: the resumed envs' 4 first observations and
    # 768 more steps
    count = json.loads((tmp_path / "normalization.json").read_text())["obs_rms"]["count"]
    assert count == pytest.approx(state["normalization"]["obs_rms"]["count"] + 4 + 768)
    again = train(config, tmp_path, progress=False, log=logged.append, resume=True)  # a finished run
    assert again == json.loads(json.dumps(record))
    assert logged[-1] == f"{tmp_path} has trained all its 1024 steps: nothing to resume"
    with pytest.raises(
        ValueError, match=r"resume point of a run of another config \(seed: 0 there, 1 here\)"
    ):
        train(RunConfig(**{**config.__dict__, "seed": 1}), tmp_path, progress=False, resume=True)
    with pytest.raises(ValueError, match="resume needs algo='ppo'"):
        train(RunConfig("Ant-v5", algo="sac", obs="raw"), tmp_path, progress=False, resume=True)


@pytest.mark.parametrize("multi", [False, True])
def test_the_lstm_policy_runs_a_sequence_per_call_with_sb3_contribs_outputs_and_gradients(multi):
    """Sequences starting episodes at their first step (as the buffer cuts them), one restarting inside."""
    torch.manual_seed(0)
    ours, theirs = lstm_policy(multi)._process_sequence, lstm_policy(multi).__mro__[1]._process_sequence
    lstm = torch.nn.LSTM(7, 5)
    for n_seq, length, start_inside in [(1, 1, False), (3, 17, False), (4, 9, True)]:
        starts = torch.zeros(n_seq, length)
        starts[:, 0] = torch.tensor([1.0, 0.0, 1.0, 0.0][:n_seq])
        if start_inside:
            starts[1, 4] = 1.0
        features = torch.randn(n_seq * length, 7, requires_grad=True)
        states = (torch.randn(1, n_seq, 5), torch.randn(1, n_seq, 5))
        results = []
        for process in (ours, theirs):
            lstm.zero_grad()
            features.grad = None
            output, (h, c) = process(features, states, starts.flatten(), lstm)
            (output.square().sum() + h.sum() + 2 * c.sum()).backward()
            grads = [features.grad.clone(), *(p.grad.clone() for p in lstm.parameters())]
            results.append([output.detach(), h.detach(), c.detach(), *grads])
        for a, b in zip(*results, strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
