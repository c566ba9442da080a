"""Train and evaluate SB3 agents on raw, proprioceptive or PI observations (`pi-gym train`, `evaluate`).

A run directory holds ``run.json`` (what was trained, by which code, how long it took, the final evaluation),
``model.zip`` (the final agent), ``normalization.json`` (the ``VecNormalize`` statistics),
``evaluations.json`` (every evaluation's episodes: the learning curve, and the final evaluation),
``checkpoints/`` (the agent and its normalization statistics every ``checkpoint_freq`` steps, which
``load_agent(run, checkpoint=steps)`` reads), ``tensorboard/`` and, for PPO, ``resume/``: the last resume
point (weights and optimizer state, normalization, evaluations so far, times, code version), from which
``train(..., resume=True)`` (``pi-gym train --resume``) goes on after a stop. Evaluations run the
deterministic policy on a fixed set of seeded episodes (:mod:`pi_gym.policies.evaluation`): the first
``eval_episodes`` every ``eval_freq`` steps, ``final_episodes`` of them at the end, the same for every run of
an env. Loading a run never unpickles: every pickled entry of SB3's archive is replaced by a value rebuilt
from ``run.json`` (see :func:`load_agent`), and the normalization statistics are JSON.
"""

from __future__ import annotations

import inspect
import json
import math
import shutil
import time
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import cache, partial
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecFrameStack,
    VecNormalize,
    sync_envs_normalization,
)
from tqdm.auto import tqdm

from ..arguments import check_keywords
from ..extras import require
from ..provenance import differences, provenance
from ..sb3 import make_sb3_vec_env, monitored_proprio_env
from ..sources import OBSERVATION_KEY
from ..wrappers.config import EncodingConfig
from ..wrappers.proprio import probe_extraction
from . import PIPolicy, PIReplayBuffer, PISACPolicy, TemporalCNNPolicy
from .ablations import ShuffledTiles
from .evaluation import EVAL_SEED, run_episodes, summary

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
OBS_MODES: dict[str, str] = {
    "raw": "the env's own observation (MLP)",
    "proprio": "the signals the PIs encode, current step (pi_gym.ProprioObservation; MLP)",
    "proprio-stack": "the signals the PIs encode over the last `window` steps (VecFrameStack; MLP)",
    "tcn": "the same window as proprio-stack, through a temporal 1-D CNN (TemporalCNNPolicy)",
    "lstm": "the current step's signals, through an LSTM (sb3-contrib's RecurrentPPO; algo ppo only)",
    "pi": "the PIs of those signals over the last `window` steps (PIPolicy)",
    "pi+proprio": "the PIs and the current step's signals (PIPolicy)",
    "pi+raw": "the PIs and the env's own observation of a Box-observation env (PIPolicy)",
    "pi+contact": "the PIs and the contact head's per-foot contact probabilities (PIPolicy)",
    "pi-shuffled": "the PIs with their tiles shuffled anew in every sample: a control (PIPolicy)",
}
"""``--obs`` modes and what each observation holds. Every mode also gets the env's other observation entries
(pi-gym's envs: ``command``, ``last_action``). Every non-image vector is normalized by ``VecNormalize``
(running mean and variance, clipped at 10, as rl-zoo does for MuJoCo); rewards are normalized too."""
PI_SAC_BUFFER = 300_000
"""SAC's default replay buffer size on PI observations (SB3's is 1 M): 6.5 GB of a quadruped's PIs in a
:class:`PIReplayBuffer`."""


@dataclass(frozen=True)
class RunConfig:
    """One training run.

    Args:
        env_id: A Gymnasium id (e.g. ``Ant-v5``, ``pi_gym/B2-v0``).
        algo: ``ppo`` or ``sac``.
        obs: One of :data:`OBS_MODES`.
        timesteps: Environment steps.
        seed: Seed of the agent and the environments.
        n_envs: Parallel environments.
        window: PI window, and the number of stacked frames for ``proprio-stack``.
        env_kwargs: Keyword arguments of ``gym.make``.
        contact_head: The bundled head (or saved model directory) for ``pi+contact``.
        eval_freq: Environment steps between evaluations.
        eval_episodes: Episodes of each evaluation during training (the first of the fixed set).
        checkpoint_freq: Environment steps between checkpoints.
        algo_kwargs: Keyword arguments of the SB3 algorithm (JSON values: learning rate, n_steps, ...).
        final_episodes: Episodes of the final evaluation.
        eval_seed: Seed of the first episode of the fixed evaluation set (episode ``i``: ``eval_seed + i``).
    """

    env_id: str
    algo: str = "ppo"
    obs: str = "pi"
    timesteps: int = 1_000_000
    seed: int = 0
    n_envs: int = 4
    window: int = 10
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    contact_head: str = "b2"
    eval_freq: int = 20_000
    eval_episodes: int = 5
    checkpoint_freq: int = 100_000
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    final_episodes: int = 50
    eval_seed: int = EVAL_SEED

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {list(ALGOS)}, got {self.algo!r}")
        if self.obs not in OBS_MODES:
            raise ValueError(f"obs must be one of {', '.join(OBS_MODES)}; got {self.obs!r}")
        if self.obs in ("lstm", "tcn") and self.algo != "ppo":
            raise ValueError(
                f"obs {self.obs!r} has an actor-critic policy (for lstm sb3-contrib's RecurrentPPO): give "
                f"algo 'ppo', got {self.algo!r}"
            )
        counts = ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq", "final_episodes")
        low = {name: getattr(self, name) for name in counts if getattr(self, name) < 1}
        if low:
            raise ValueError(f"{', '.join(counts)} must be >= 1, got {low}")
        if self.window < 3:
            raise ValueError(f"window must be at least 3 steps (a PI's shortest), got {self.window}")
        check_keywords(algorithm(self), self.algo_kwargs, what=f"algo_kwargs of {self.algo}", positional=2)


def algorithm(config: RunConfig) -> type[BaseAlgorithm]:
    """The SB3 algorithm class of a run: ``ALGOS[config.algo]``, sb3-contrib's ``RecurrentPPO`` for ``lstm``.

    Raises:
        MissingExtraError: For ``lstm`` without sb3-contrib, naming the extra that installs it.
    """
    if config.obs != "lstm":
        return ALGOS[config.algo]
    return require("sb3_contrib", "recurrent", "obs 'lstm' (RecurrentPPO)").RecurrentPPO


class _Evaluations(BaseCallback):
    """Every ``every`` steps, the agent on the first episodes of the fixed evaluation set (the curve).

    Counts the wall and CPU seconds it spends, which the training rates leave out.
    """

    def __init__(self, env: VecEnv, every: int, first_seed: int) -> None:
        super().__init__()
        self.env, self.every, self.first_seed = env, every, first_seed
        self.curve: list[dict[str, Any]] = []
        self.seconds = self.cpu_seconds = 0.0

    def _on_step(self) -> bool:
        if self.num_timesteps // self.every > len(self.curve):
            start, cpu = time.perf_counter(), time.process_time()
            sync_envs_normalization(self.training_env, self.env)
            episodes = run_episodes(self.env, self.model, self.first_seed)
            self.curve.append({"timesteps": int(self.num_timesteps), "episodes": episodes})
            self.seconds += time.perf_counter() - start
            self.cpu_seconds += time.process_time() - cpu
        return True


class TrainingProgress(BaseCallback):
    """A progress bar over environment steps that also moves during the gradient updates between rollouts.

    On-policy algorithms (PPO, A2C) spend most of their time in the updates after each rollout, where SB3
    calls no callback; an optimizer step hook shows the update's progress (``update 120/320``) instead.
    """

    def _on_training_start(self) -> None:
        total = self.locals["total_timesteps"] - self.model.num_timesteps
        self.bar = tqdm(total=total, unit="step", desc="rollout", dynamic_ncols=True)
        self.hook = None
        if hasattr(self.model, "n_epochs"):  # PPO, RecurrentPPO: the gradient steps of one update
            size = self.model.n_steps * self.model.n_envs
            self.updates = self.model.n_epochs * -(-size // self.model.batch_size)
            self.done = 0
            self.hook = self.model.policy.optimizer.register_step_post_hook(self._on_gradient_step)

    def _on_gradient_step(self, *_: Any) -> None:
        self.done += 1
        if self.done % max(self.updates // 40, 1) == 0 or self.done == self.updates:
            self.bar.set_description(f"update {self.done}/{self.updates}")

    def _on_rollout_start(self) -> None:
        self.bar.set_description("rollout")
        self.done = 0

    def _on_rollout_end(self) -> None:
        if self.hook is not None:
            self.bar.set_description(f"update 0/{self.updates}")

    def _on_step(self) -> bool:
        self.bar.update(self.model.n_envs)
        return True

    def _on_training_end(self) -> None:
        if self.hook is not None:
            self.hook.remove()
        self.bar.close()


def _normalized(config: RunConfig, venv: VecEnv, training: bool) -> VecNormalize:
    """``venv`` under ``VecNormalize`` of every float vector (rl-zoo's MuJoCo ``normalize: true``)."""
    space, keys = venv.observation_space, None
    if isinstance(space, gym.spaces.Dict):
        keys = [k for k, sub in space.spaces.items() if sub.dtype != np.uint8]
    norm_obs = keys is None or bool(keys)
    default_gamma = inspect.signature(algorithm(config)).parameters["gamma"].default
    return VecNormalize(
        venv, training=training, norm_obs=norm_obs, norm_reward=training,
        norm_obs_keys=keys if norm_obs else None, gamma=config.algo_kwargs.get("gamma", default_gamma),
    )  # fmt: skip


def make_env(config: RunConfig, n_envs: int, seed: int, training: bool = True) -> VecEnv:
    """The vector env of a run: observations as ``config.obs`` says, normalized, sub-envs in a ``Monitor``.

    ``training=False`` (evaluation) freezes the normalization statistics and leaves rewards as they are.

    Raises:
        ValueError: For ``pi+raw`` on an env whose observation is a ``Dict`` (it has no one vector to pass).
    """
    if config.obs == "raw":
        venv: VecEnv = make_vec_env(config.env_id, n_envs, seed=seed, env_kwargs=config.env_kwargs)
    elif config.obs in ("proprio", "proprio-stack", "tcn", "lstm"):
        shared = probe_extraction(config.env_id, EncodingConfig(), config.env_kwargs).extraction
        venv = DummyVecEnv(
            [partial(monitored_proprio_env, config.env_id, config.env_kwargs, shared)] * n_envs
        )
        venv.seed(seed)
    else:
        if config.obs == "pi+raw":
            probe = gym.make(config.env_id, **config.env_kwargs)
            space = probe.observation_space
            probe.close()
            if isinstance(space, gym.spaces.Dict):
                raise ValueError(
                    f"obs 'pi+raw' passes an env's Box observation beside its PIs; {config.env_id}'s is a "
                    f"Dict of {list(space.spaces)}: use 'pi+proprio', or 'pi' (which keeps its other entries)"
                )
        venv = make_sb3_vec_env(
            config.env_id, n_envs, env_kwargs=config.env_kwargs, window=config.window,
            include_proprio=config.obs == "pi+proprio",
            contact_head=config.contact_head if config.obs == "pi+contact" else None,
            passthrough=(OBSERVATION_KEY,) if config.obs == "pi+raw" else None,
        )  # fmt: skip
        venv.seed(seed)
        if config.obs == "pi-shuffled":
            venv = ShuffledTiles(venv, seed)
    venv = _normalized(config, venv, training)
    return VecFrameStack(venv, config.window) if config.obs in ("proprio-stack", "tcn") else venv


def policy_for(config: RunConfig, env: VecEnv) -> Any:
    """The policy of a run.

    :class:`PIPolicy` on PIs, :class:`TemporalCNNPolicy` for ``tcn``, sb3-contrib's LSTM policy for ``lstm``
    (run a sequence at a time: :func:`lstm_policy`), SB3's MLP (multi-input for a ``Dict``) otherwise.
    """
    multi = isinstance(env.observation_space, gym.spaces.Dict)
    if config.obs.startswith("pi"):
        return PIPolicy if config.algo == "ppo" else PISACPolicy
    if config.obs == "tcn":
        return TemporalCNNPolicy
    if config.obs == "lstm":
        return lstm_policy(multi)
    return "MultiInputPolicy" if multi else "MlpPolicy"


@cache
def lstm_policy(multi: bool) -> type:
    """sb3-contrib's ``MultiInputLstmPolicy`` (``multi``) or ``MlpLstmPolicy``, a sequence per LSTM call.

    sb3-contrib's policy steps its LSTMs one step at a time, in Python, through every sequence of a batch that
    holds an episode start, so as to zero the states there. That is nearly every training minibatch (a
    rollout's first step is a start), and it makes the updates of the ``b2-history`` set about 9 times as long
    as with a call per sequence. ``RecurrentRolloutBuffer`` cuts its sequences at episode starts, so a start
    is only ever a sequence's first step: this policy zeroes the initial states of the sequences that start an
    episode and runs each sequence through the LSTM in one call, which computes the same outputs and
    gradients. A batch with a start inside a sequence (there is none in training or in rollouts) goes through
    sb3-contrib's loop.

    Raises:
        MissingExtraError: Without sb3-contrib, naming the extra that installs it.
    """
    policies = require("sb3_contrib.common.recurrent.policies", "recurrent", "obs 'lstm' (RecurrentPPO)")
    base = policies.RecurrentMultiInputActorCriticPolicy if multi else policies.RecurrentActorCriticPolicy
    step_by_step = base._process_sequence

    def process_sequence(
        features: torch.Tensor,
        lstm_states: tuple[torch.Tensor, torch.Tensor],
        episode_starts: torch.Tensor,
        lstm: torch.nn.LSTM,
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        n_seq = lstm_states[0].shape[1]
        starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)  # (max length, n_seq)
        if torch.any(starts[1:] != 0.0):
            return step_by_step(features, lstm_states, episode_starts, lstm)
        keep = (1.0 - starts[0]).view(1, n_seq, 1)
        sequences = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
        output, states = lstm(sequences, (keep * lstm_states[0], keep * lstm_states[1]))
        return torch.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), states

    name = "SequenceMultiInputLstmPolicy" if multi else "SequenceMlpLstmPolicy"
    return type(name, (base,), {"__module__": __name__, "_process_sequence": staticmethod(process_sequence)})


def _policy_kwargs(config: RunConfig) -> dict[str, Any]:
    """``algo_kwargs["policy_kwargs"]``, with the window a ``tcn`` extractor needs."""
    kwargs = dict(config.algo_kwargs.get("policy_kwargs", {}))
    if config.obs == "tcn":
        kwargs["features_extractor_kwargs"] = {
            "window": config.window,
            **kwargs.get("features_extractor_kwargs", {}),
        }
    return kwargs


def fitted_kwargs(config: RunConfig) -> tuple[dict[str, Any], int, str | None]:
    """The algorithm's keyword arguments, the steps it will train, and a note where they differ from asked.

    PPO trains whole rollouts of ``n_steps x n_envs`` steps: a budget below one default rollout gets
    ``n_steps`` fitted to it (``ceil(timesteps / n_envs)``, with ``batch_size`` at most the rollout); a
    budget that is not a whole number of rollouts is rounded up, and the note says so. SAC on PIs stores
    them in a :class:`PIReplayBuffer` of :data:`PI_SAC_BUFFER` transitions unless told otherwise.

    Example:
        >>> fitted_kwargs(RunConfig("Ant-v5", timesteps=2048))[:2]
        ({'n_steps': 512, 'batch_size': 64}, 2048)
    """
    kwargs = dict(config.algo_kwargs)
    if config.algo == "sac" and config.obs.startswith("pi"):
        kwargs.setdefault("replay_buffer_class", PIReplayBuffer)
        kwargs.setdefault("buffer_size", PI_SAC_BUFFER)
    if config.algo != "ppo":
        return kwargs, config.timesteps, None
    if "policy_kwargs" in kwargs or config.obs == "tcn":
        kwargs["policy_kwargs"] = _policy_kwargs(config)
    defaults = inspect.signature(PPO).parameters
    n_steps = kwargs.get("n_steps", defaults["n_steps"].default)
    if "n_steps" not in kwargs and config.timesteps < n_steps * config.n_envs:
        n_steps = kwargs["n_steps"] = max(math.ceil(config.timesteps / config.n_envs), 2)
        batch = kwargs.get("batch_size", defaults["batch_size"].default)
        kwargs["batch_size"] = min(batch, n_steps * config.n_envs)
    rollout = n_steps * config.n_envs
    trained = math.ceil(config.timesteps / rollout) * rollout
    note = None
    if trained != config.timesteps:
        note = (
            f"PPO trains whole rollouts of n_steps x n_envs = {n_steps} x {config.n_envs} = {rollout} steps: "
            f"training {trained} steps for the {config.timesteps} asked"
        )
    return kwargs, trained, note


class _Checkpoints(CheckpointCallback):
    """SB3's checkpoints, each with the normalization statistics of its step beside it, as JSON.

    SB3 would pickle the ``VecNormalize`` (``save_vecnormalize``); here each ``rl_model_<steps>_steps.zip``
    gets ``rl_model_normalization_<steps>_steps.json``, which :func:`load_agent` reads.
    """

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            path = Path(self._checkpoint_path("normalization_", extension="json"))  # its folder made by SB3
            path.write_text(json.dumps(_normalization_state(self.training_env)))
        return super()._on_step()


class _ResumePoint(BaseCallback):
    """Saves a PPO run's resume point in ``folder`` at the first rollout start ``every`` steps after the last.

    A rollout start is where PPO has trained on every step it counted, so a run resumed from here trains
    whole rollouts as an uninterrupted one does. The point is written to ``folder.new`` and then swapped in,
    so a stop while saving leaves the previous point (or the new one, complete) behind.
    """

    def __init__(
        self, config: RunConfig, folder: Path, evaluation: _Evaluations, clock: _Clock, segments: list[dict]
    ) -> None:
        super().__init__()
        self.config, self.folder, self.evaluation, self.clock = config, folder, evaluation, clock
        self.segments = segments
        self.saved = 0

    def _on_training_start(self) -> None:
        self.saved = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        if self.model.num_timesteps - self.saved >= self.config.checkpoint_freq:
            self.save()

    def _on_step(self) -> bool:
        return True

    def save(self) -> None:
        new = self.folder.with_name(self.folder.name + ".new")
        shutil.rmtree(new, ignore_errors=True)
        new.mkdir(parents=True)
        self.model.save(new / "model.zip")
        state = {
            "config": asdict(self.config),
            "num_timesteps": int(self.model.num_timesteps),
            **self.clock.totals(self.evaluation),
            "normalization": _normalization_state(self.model.get_env()),
            "curve": self.evaluation.curve,
            "segments": self.segments,
        }
        (new / "state.json").write_text(json.dumps(state))
        shutil.rmtree(self.folder, ignore_errors=True)
        new.replace(self.folder)
        self.saved = self.model.num_timesteps


@dataclass
class _Clock:
    """Wall and CPU seconds of a run, over every segment of a resumed one."""

    seconds: float = 0.0
    cpu_seconds: float = 0.0
    evaluation_seconds: float = 0.0
    evaluation_cpu_seconds: float = 0.0
    start: float = field(default_factory=time.perf_counter)
    cpu: float = field(default_factory=time.process_time)
    TOTALS: ClassVar[tuple[str, ...]] = (
        "seconds", "cpu_seconds", "evaluation_seconds", "evaluation_cpu_seconds"
    )  # fmt: skip

    def totals(self, evaluation: _Evaluations) -> dict[str, float]:
        return {
            "seconds": self.seconds + time.perf_counter() - self.start,
            "cpu_seconds": self.cpu_seconds + time.process_time() - self.cpu,
            "evaluation_seconds": self.evaluation_seconds + evaluation.seconds,
            "evaluation_cpu_seconds": self.evaluation_cpu_seconds + evaluation.cpu_seconds,
        }


def same_config(config: RunConfig, recorded: dict[str, Any]) -> bool:
    """Whether ``recorded`` (a ``run.json`` or resume point's ``config``, read from JSON) is ``config``.

    Example:
        >>> config = RunConfig("Ant-v5", obs="raw")
        >>> same_config(config, json.loads(json.dumps(asdict(config))))
        True
    """
    return recorded == json.loads(json.dumps(asdict(config)))


def config_difference(config: RunConfig, recorded: dict[str, Any]) -> str:
    """The fields in which ``recorded`` (a config read from JSON) differs from ``config``, as one line.

    Example:
        >>> config_difference(RunConfig("Ant-v5", seed=1), asdict(RunConfig("Ant-v5")))
        'seed: 0 there, 1 here'
    """
    return differences(recorded, json.loads(json.dumps(asdict(config))))


def _resume_state(config: RunConfig, folder: Path, allow_new_commit: bool) -> dict[str, Any] | None:
    """The resume point saved in ``folder`` (or its ``.new`` twin, complete), ``None`` where there is none.

    Raises:
        ValueError: If the point was saved by a run of another config, or by other code (another commit, or
            a tree with changes) unless ``allow_new_commit``, or the algorithm is not PPO.
    """
    if config.algo != "ppo":
        raise ValueError(
            f"resume needs algo='ppo' (an off-policy replay buffer is not saved), got {config.algo!r}"
        )
    for candidate in (folder, folder.with_name(folder.name + ".new")):
        if (candidate / "state.json").is_file():
            state = json.loads((candidate / "state.json").read_text())
            if not same_config(config, state["config"]):
                raise ValueError(
                    f"{candidate} is the resume point of a run of another config "
                    f"({config_difference(config, state['config'])}); remove it or train into another "
                    "directory"
                )
            last, now = state["segments"][-1], provenance()
            if (last["commit"], last["dirty"]) != (now["commit"], now["dirty"]) and not allow_new_commit:
                raise ValueError(
                    f"{candidate} was trained by commit {last['commit']} (dirty: {last['dirty']}), this code "
                    f"is {now['commit']} (dirty: {now['dirty']}); check out that commit, or allow the change "
                    "(--allow-new-commit), which the record then lists"
                )
            state["model"] = candidate / "model.zip"
            return state
    return None


def train(
    config: RunConfig,
    out: str | Path,
    progress: bool = True,
    log: Callable[[str], Any] = print,
    resume: bool = False,
    allow_new_commit: bool = False,
) -> dict[str, Any]:
    """Train one agent with evaluation and checkpoint callbacks; save it and ``run.json`` in ``out``.

    Returns the run record: the config, the code and packages that trained it (``segments``: one per
    stretch of training, with its first step and :func:`~pi_gym.provenance.provenance`), the steps trained,
    wall time (and how much of it went to evaluations), training steps per second (steps trained over the
    time left after evaluations), the same over the process's CPU time (which other processes on a shared
    machine disturb far less), the policy's parameter count and the final evaluation
    (``config.final_episodes`` seeded episodes, deterministic actions; each episode in
    ``evaluations.json``). ``log`` gets the note of :func:`fitted_kwargs` where the steps differ from asked.

    PPO runs save a resume point in ``out/resume`` every ``config.checkpoint_freq`` steps (at a rollout
    start). ``resume=True`` goes on from it where there is one: the weights, optimizer state, normalization
    statistics, evaluations so far and times are restored, the envs start new episodes, and the run trains
    the steps it has left; its record sums the times of every segment. A resumed run is not bit-identical to
    an uninterrupted one (the envs and random streams restart), but evaluates on the same episodes. A resume
    point of another config is refused; one of other code unless ``allow_new_commit``.

    Example:
        >>> record = train(RunConfig("Ant-v5", obs="raw", timesteps=64, eval_episodes=1), "/tmp/doc_run",
        ...                progress=False, log=lambda _: None)  # doctest: +SKIP
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs, trained, note = fitted_kwargs(config)
    if note is not None:
        log(note)
    if resume and (finished := _finished_record(out, config, trained)) is not None:
        log(f"{out} has trained all its {trained} steps: nothing to resume")
        return finished
    state = _resume_state(config, out / "resume", allow_new_commit) if resume else None
    env = make_env(config, config.n_envs, config.seed)
    curve_env = make_env(config, config.eval_episodes, config.eval_seed, training=False)
    agent = algorithm(config)(
        policy_for(config, env), env, seed=config.seed, tensorboard_log=str(out / "tensorboard"), **kwargs
    )
    evaluation = _Evaluations(curve_env, config.eval_freq, config.eval_seed)
    callbacks: list[BaseCallback] = [
        evaluation,
        _Checkpoints(max(config.checkpoint_freq // config.n_envs, 1), str(out / "checkpoints")),
    ]
    clock = _Clock()
    segments = [] if state is None else state["segments"]
    segments.append({"from_step": 0 if state is None else state["num_timesteps"], **provenance()})
    if state is not None:
        agent.set_parameters(str(state["model"]), exact_match=True)
        agent.num_timesteps = state["num_timesteps"]
        _load_normalization(env, state["normalization"])
        evaluation.curve = state["curve"]
        for callback in callbacks[1:]:  # checkpoints stay on the uninterrupted run's grid
            callback.n_calls = state["num_timesteps"] // config.n_envs
        clock = _Clock(*(state[k] for k in _Clock.TOTALS))
        log(f"resuming {out} at step {agent.num_timesteps} of {trained}")
    if config.algo == "ppo":
        callbacks.append(_ResumePoint(config, out / "resume", evaluation, clock, segments))
    if progress:
        callbacks.append(TrainingProgress())
    agent.learn(trained - agent.num_timesteps, callback=callbacks, reset_num_timesteps=state is None)
    totals = clock.totals(evaluation)
    curve_env.close()
    agent.save(out / "model.zip")
    (out / "normalization.json").write_text(json.dumps(_normalization_state(env)))
    final_env = make_env(config, config.final_episodes, config.eval_seed, training=False)
    sync_envs_normalization(env, final_env)
    final = _final_evaluation(agent, final_env, config, progress)
    (out / "evaluations.json").write_text(json.dumps({"curve": evaluation.curve, "final": final}))
    record = {
        "config": asdict(config),
        "segments": segments,
        "trained_steps": int(agent.num_timesteps),
        "parameters": sum(p.numel() for p in agent.policy.parameters()),
        "seconds": totals["seconds"],
        "evaluation_seconds": totals["evaluation_seconds"],
        "steps_per_second": agent.num_timesteps / (totals["seconds"] - totals["evaluation_seconds"]),
        "cpu_seconds": totals["cpu_seconds"],
        "steps_per_cpu_second": agent.num_timesteps
        / (totals["cpu_seconds"] - totals["evaluation_cpu_seconds"]),
        "final": summary(final),
    }
    (out / "run.json").write_text(json.dumps(record, indent=1))
    env.close()
    final_env.close()
    return record


def _finished_record(out: Path, config: RunConfig, trained: int) -> dict[str, Any] | None:
    """The record of a run in ``out`` that trained all of ``config``'s ``trained`` steps, if there is one."""
    try:
        record = json.loads((out / "run.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    same = same_config(config, record.get("config"))
    return record if same and record.get("trained_steps", 0) >= trained else None  # SAC rounds up to n_envs


def _final_evaluation(
    agent: BaseAlgorithm, env: VecEnv, config: RunConfig, progress: bool
) -> list[dict[str, Any]]:
    """The agent on ``config.final_episodes`` episodes of the fixed set, with a bar while it runs."""
    with tqdm(
        total=1, desc=f"final evaluation ({config.final_episodes} episodes)", disable=not progress
    ) as bar:
        episodes = run_episodes(env, agent, config.eval_seed)
        bar.update(1)
    return episodes


def _vec_normalize(env: VecEnv) -> VecNormalize:
    """The ``VecNormalize`` inside a run's env (:func:`make_env` always adds one)."""
    while not isinstance(env, VecNormalize):
        env = env.venv
    return env


def _rms_state(rms: RunningMeanStd) -> dict[str, Any]:
    return {"mean": np.asarray(rms.mean).tolist(), "var": np.asarray(rms.var).tolist(), "count": rms.count}


def _set_rms(rms: RunningMeanStd, state: dict[str, Any]) -> None:
    rms.mean, rms.var, rms.count = np.asarray(state["mean"]), np.asarray(state["var"]), state["count"]


def _normalization_state(env: VecEnv) -> dict[str, Any]:
    """The ``VecNormalize`` statistics of a run as JSON values (SB3 itself would pickle them)."""
    norm = _vec_normalize(env)
    obs = None
    if norm.norm_obs:
        rms = norm.obs_rms
        obs = {k: _rms_state(r) for k, r in rms.items()} if isinstance(rms, dict) else _rms_state(rms)
    return {"obs_rms": obs, "ret_rms": _rms_state(norm.ret_rms)}


def _load_normalization(env: VecEnv, state: dict[str, Any]) -> None:
    """Set the ``VecNormalize`` statistics of ``env`` from :func:`_normalization_state`'s values."""
    norm = _vec_normalize(env)
    if state["obs_rms"] is not None:
        if isinstance(norm.obs_rms, dict):
            for key, values in state["obs_rms"].items():
                _set_rms(norm.obs_rms[key], values)
        else:
            _set_rms(norm.obs_rms, state["obs_rms"])
    _set_rms(norm.ret_rms, state["ret_rms"])


def load_agent(
    run: str | Path, n_envs: int = 1, checkpoint: int | None = None
) -> tuple[BaseAlgorithm, RunConfig, VecEnv]:
    """The final agent of a run directory, its config, and an evaluation env of ``n_envs`` sub-envs.

    With ``checkpoint`` (a step), the agent is the run's checkpoint of that step in ``checkpoints/``.

    SB3 archives store some entries (spaces, schedules, policy keyword arguments, the last observation) with
    cloudpickle; every such entry is replaced by a value rebuilt from ``run.json`` or by ``None``, so loading
    executes no pickled code. The agent is for acting: its learning rate is 0, so ``agent.learn`` changes
    nothing (``pi-gym train --resume`` goes on training a run). The weights are read by
    ``torch.load(weights_only=True)``. The env runs the first ``n_envs`` episodes of the run's fixed
    evaluation set (:func:`run_episodes`) with the observation normalization of the same step
    (``normalization.json``, or the checkpoint's own).

    Raises:
        ValueError: If ``run`` has no ``run.json`` or ``model.zip``, or no checkpoint of step ``checkpoint``
            (the message lists the steps it has).

    Example:
        >>> agent, config, env = load_agent("runs/ant-pi-0", checkpoint=500_000)  # doctest: +SKIP
    """
    run = Path(run)
    model, normalization = run / "model.zip", run / "normalization.json"
    if checkpoint is not None:
        model, normalization = _checkpoint_files(run, checkpoint)
        if not (model.is_file() and normalization.is_file()):
            saved = (int(p.stem.split("_")[2]) for p in run.glob("checkpoints/rl_model_*[0-9]_steps.zip"))
            # those with both files (a checkpoint of earlier versions holds weights only)
            steps = [s for s in saved if all(p.is_file() for p in _checkpoint_files(run, s))]
            raise ValueError(
                f"{run} has no checkpoint of step {checkpoint} with its normalization statistics; it has "
                f"{', '.join(map(str, sorted(steps))) or 'none'}"
            )
    # a finished run's record, or (a checkpoint of a PPO run still training or stopped) its resume point's
    recorded = (
        run / "run.json" if checkpoint is None or (run / "run.json").is_file() else run / "resume/state.json"
    )
    try:
        config = RunConfig(**json.loads(recorded.read_text())["config"])
        with zipfile.ZipFile(model) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, json.JSONDecodeError, zipfile.BadZipFile) as err:
        raise ValueError(
            f"{run} is not a pi-gym training run ({recorded.name} and {model.name}): {err}"
        ) from None
    env = make_env(config, n_envs, config.eval_seed, training=False)
    if normalization.is_file():
        _load_normalization(env, json.loads(normalization.read_text()))
    custom: dict[str, Any] = {k: None for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    custom.update(
        observation_space=env.observation_space, action_space=env.action_space,
        policy_class=policy_for(config, env), policy_kwargs=_policy_kwargs(config),
        lr_schedule=_constant, learning_rate=0.0, clip_range=_constant, clip_range_vf=None,
    )  # fmt: skip
    if "buffer_size" in data:  # an off-policy agent: no replay buffer of the training run's size to evaluate
        custom.update(buffer_size=1, train_freq=1)  # train_freq is pickled; it schedules no evaluation
    cls = algorithm(config)
    if isinstance(custom["policy_class"], str):
        custom["policy_class"] = cls.policy_aliases[custom["policy_class"]]
    agent = cls.load(model, env=env, custom_objects=custom)
    return agent, config, env


def _checkpoint_files(run: Path, step: int) -> tuple[Path, Path]:
    """The agent and the normalization statistics that :class:`_Checkpoints` saves at ``step``."""
    return (
        run / f"checkpoints/rl_model_{step}_steps.zip",
        run / f"checkpoints/rl_model_normalization_{step}_steps.json",
    )


def _constant(_: float) -> float:
    return 0.0


def evaluate(
    run: str | Path, episodes: int = 10, progress: bool = True, checkpoint: int | None = None
) -> dict[str, float | None]:
    """A run's final agent on the first ``episodes`` episodes of its fixed evaluation set (deterministic).

    With ``checkpoint`` (a step), the run's checkpoint of that step instead. Returns the means of
    :data:`~pi_gym.policies.evaluation.METRICS` (return, length, fall rate, tracking errors) and the episode
    count; ``progress`` shows a bar while the episodes run side by side.
    """
    agent, config, env = load_agent(run, episodes, checkpoint)
    with tqdm(total=1, desc=f"evaluate ({episodes} episodes)", disable=not progress) as bar:
        episodes_run = run_episodes(env, agent, config.eval_seed)
        bar.update(1)
    env.close()
    return summary(episodes_run)
