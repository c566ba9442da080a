"""The RL benchmark's sets: which env, which modes, which seeds, and the one PPO configuration of each.

These are research settings, kept apart from :mod:`pi_gym.policies.train` (what a user trains with). Every
number in ``docs/results.md``'s policy section comes from these sets through ``benchmarks/rl.py``.

``ant`` anchors the benchmark: Ant-v5 on raw observations with rl-zoo's PPO configuration for Ant
(``hyperparams/ppo.yml``: ``normalize: true``, 1 M steps, SB3's PPO defaults) is compared with rl-zoo's
published 1,327 +- 452 for Ant-v3. What differs for v5, and why: Ant-v3 under mujoco-py 2 observed contact
forces that were always zero (openai/gym#2593) and so paid no contact cost; v5 observes and pays real ones
unless told not to, so the set turns both off (``include_cfrc_ext_in_observation=False``,
``contact_cost_weight=0``), which is Ant-v3 as rl-zoo ran it. rl-zoo steps one env for 2,048 steps per
update; this set steps 8 envs for 256 (the same 2,048 samples and 320 minibatch updates per rollout, the
policy batched over the envs), so that a run fits 45 minutes of one core.

``b2-history`` is a task where history matters: the blind B2 (no base velocity or other privileged state
in any mode's observation) on uneven ground and stairs with random commands, and at every reset the
dynamics of RMA (Kumar et al. 2021) that one proprioceptive sample cannot reveal — friction 0.2-1.0, a
0-20 kg payload, motor strength 0.9-1.1, stiffness and damping 0.8-1.2 times nominal, 0-20 ms of action
latency. The policy adds bounded joint offsets (0.2 rad) to the kinematic reference trot, so learning
starts from a walking robot: the reference gait alone is a baseline, and so is a robot holding its
standing pose, on the same episodes.
"""

from __future__ import annotations

from .benchmark import BenchmarkSet

ANT_ENV = {"include_cfrc_ext_in_observation": False, "contact_cost_weight": 0.0}
"""Ant-v5 as Ant-v3 ran under mujoco-py 2 (see the module docstring)."""

B2_HISTORY_ENV = {
    "terrain": ["uneven", "stairs"],
    "friction": [0.2, 1.0],
    "payload": [0.0, 20.0],
    "motor_strength": [0.9, 1.1],
    "kp_scale": [0.8, 1.2],
    "kd_scale": [0.8, 1.2],
    "latency": [0.0, 0.02],
    "action_type": "residual",
    "gait": "trot",
}
"""The history task's env arguments (``pi_gym/B2-v0``)."""

B2_WIDTHS = {
    "proprio": {"net_arch": [208, 208]},
    "proprio-stack": {"net_arch": [76, 76]},
    "tcn": {"features_extractor_kwargs": {"embed": 64, "features_dim": 160}},
    "lstm": {"lstm_hidden_size": 80},
}
"""Policy widths of the history task's modes, chosen so that every policy has about 120,000 parameters (the
PI policies' count at their defaults; the table prints each). ``lstm`` is sb3-contrib's recurrent policy
as it comes, at a hidden size of 80: one LSTM for the actor and one for the critic, each followed by SB3's
64-64 MLP (116,185 parameters); pi-gym runs each of its training sequences through the LSTM in one call
(:func:`~pi_gym.policies.train.lstm_policy`, the same outputs and gradients as sb3-contrib's step-by-step
loop), which brings its runs from about 1.6 times a ``pi`` run's time to about 0.75 times."""

PPO_ZOO = {"n_steps": 256, "batch_size": 64, "n_epochs": 10}
"""rl-zoo's PPO for Ant (SB3's defaults) on 8 envs: 256 steps each per rollout, 2,048 in all."""

SETS: dict[str, BenchmarkSet] = {
    s.name: s
    for s in (
        BenchmarkSet(
            "ant", "Ant-v5", ANT_ENV, modes=("raw", "proprio", "pi", "pi+proprio", "pi+raw"), seeds=(0, 1, 2),
            timesteps=1_000_000, n_envs=8, algo_kwargs=PPO_ZOO, reference="raw", metrics=("return", "fell"),
            baselines={"stand": {"env_kwargs": {}, "what": "zero torques: the Ant lies still on its legs"}},
            anchor=("rl-zoo PPO, Ant-v3, 1 M steps", 1327.0, 452.0),
        ),
        BenchmarkSet(
            "b2-history", "pi_gym/B2-v0", B2_HISTORY_ENV,
            modes=(
                "proprio", "proprio-stack", "tcn", "lstm", "pi", "pi+proprio", "pi+contact", "pi-shuffled"
            ),
            seeds=(0, 1, 2, 3, 4), timesteps=1_000_000, n_envs=8,
            algo_kwargs={"n_steps": 256, "batch_size": 512, "n_epochs": 5}, policy_kwargs=B2_WIDTHS,
            reference="proprio",
            metrics=("tracking_error", "fell", "return"), contact_head="b2-mlp",
            baselines={
                "reference gait": {"env_kwargs": {}, "what": "zero residual: the kinematic trot alone"},
                "stand": {
                    "env_kwargs": {"action_type": "position", "gait": None},
                    "what": "zero position action: the standing pose held",
                },
            },
        ),
    )
}  # fmt: skip
"""The benchmark's sets by name."""
