"""What each observation of the history task holds of its hidden state: regression probes on rollouts.

    python benchmarks/history_probe.py --envs 8 --steps 4000 --seeds 0,1,2 --json runs/history-probe.json

Rolls out ``pi_gym/B2-v0`` as the ``b2-history`` set configures it (the reference trot with a zero residual,
the dynamics of RMA drawn at every reset, episodes of ``--episode-steps``) and trains one small regressor per
observation to read, at every step from the window's 10th on, the episode's hidden dynamics and the base's
true velocity: an MLP on the current step (``proprio``), an MLP on the last 10 steps (``proprio-stack``),
the PI policies' extractor on the PIs of the last 10 steps (``pi``), and that extractor on PIs with one kind
of sub-image kept and the other three blanked (``pi:slope``, ``pi:spike``, ``pi:polar``, ``pi:cymatic``).
Per seed (its own rollouts), episodes are split 70 / 30; the table gives each target's R² on the held-out
episodes (0: no better than their mean) over the seeds. Each finished seed goes into ``--json`` at once, with
the code that made it; a stopped run resumes from it. Like the policies, the regressors see no privileged
state: what a probe cannot read here, a policy of the same input has to do without.
"""

from __future__ import annotations

import argparse
from collections import deque
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from torch import nn

from pi_gym.envs.locomotion import DYNAMICS
from pi_gym.policies.extractors import PIExtractor
from pi_gym.policies.sets import B2_HISTORY_ENV
from pi_gym.provenance import provenance
from pi_gym.records import add_run, interval_text, mean_ci, open_runs
from pi_gym.sb3 import make_sb3_vec_env

SUBIMAGES = {"slope": (0, 0), "spike": (0, 1), "polar": (1, 0), "cymatic": (1, 1)}
"""Each sub-image's quadrant (row, column) in a PI tile (docs/encoding.md)."""

WINDOW = 10
TARGETS = (*DYNAMICS, "base_vx", "base_vy")
MODELS = ("proprio", "proprio-stack", "pi", *(f"pi:{k}" for k in SUBIMAGES))
"""The probes: an MLP on the current step or the stacked window, the PI extractor on all or one sub-image."""


def collect(envs: int, steps: int, episode_steps: int, seed: int) -> dict[str, NDArray]:
    """``steps`` steps of ``envs`` envs: the PIs, the current and stacked vectors, targets and episode ids.

    A sample is the observation after a step and what ``info`` says of that step's episode; an episode's
    first ``WINDOW - 1`` samples (a padded window) and the step that ends it are left out.
    """
    kwargs = {**B2_HISTORY_ENV, "max_episode_steps": episode_steps}
    venv = make_sb3_vec_env("pi_gym/B2-v0", envs, env_kwargs=kwargs, window=WINDOW, include_proprio=True)
    venv.seed(seed)
    obs = venv.reset()
    images = [k for k, s in venv.observation_space.spaces.items() if s.dtype == np.uint8]
    history = [deque([obs["proprio"][i]] * WINDOW, maxlen=WINDOW) for i in range(envs)]
    age, episode, count = np.zeros(envs, int), np.arange(envs), envs
    out: dict[str, list] = {k: [] for k in (*images, "proprio", "stack", "targets", "episode")}
    action = np.zeros((envs, *venv.action_space.shape), dtype=np.float32)
    for _ in range(steps):
        obs, _, dones, infos = venv.step(action)
        for i, info in enumerate(infos):
            if dones[i]:
                history[i] = deque([obs["proprio"][i]] * WINDOW, maxlen=WINDOW)
                age[i], episode[i], count = 0, count, count + 1
                continue
            history[i].append(obs["proprio"][i])
            age[i] += 1
            if age[i] < WINDOW - 1:
                continue
            for k in images:
                out[k].append(obs[k][i])
            out["proprio"].append(obs["proprio"][i])
            out["stack"].append(np.concatenate(history[i]))
            out["targets"].append([*(info["dynamics"][d] for d in DYNAMICS), *info["base_lin_vel"][:2]])
            out["episode"].append(episode[i])
    venv.close()
    return {k: np.asarray(v) for k, v in out.items()}


def keep_subimage(image: NDArray, kind: str, window: int = WINDOW) -> NDArray:
    """PI images ``(B, 3, H, W)`` with only the ``kind`` quadrant of every ``2w x 2w`` tile, the rest 0.

    Example:
        >>> x = np.arange(16, dtype=np.uint8).reshape(1, 1, 4, 4).repeat(3, axis=1)
        >>> keep_subimage(x, "spike", window=2)[0, 0]
        array([[0, 0, 2, 3],
               [0, 0, 6, 7],
               [0, 0, 0, 0],
               [0, 0, 0, 0]], dtype=uint8)
    """
    b, c, h, w = image.shape
    tiles = image.reshape(b, c, h // (2 * window), 2, window, w // (2 * window), 2, window)
    mask = np.zeros((2, 2), dtype=bool)
    mask[SUBIMAGES[kind]] = True
    return (tiles * mask[None, None, None, :, None, None, :, None]).reshape(image.shape)


class PIProbe(nn.Module):
    """The PI policies' extractor (:class:`PIExtractor`, raw pixels) and a linear read-out."""

    def __init__(self, shapes: dict[str, tuple[int, ...]], n_out: int) -> None:
        super().__init__()
        space = spaces.Dict({k: spaces.Box(0, 255, s, np.uint8) for k, s in shapes.items()})
        self.extractor = PIExtractor(space, image_scale=1 / 255)
        self.out = nn.Linear(self.extractor.features_dim, n_out)

    def forward(self, x: dict[str, torch.Tensor]) -> torch.Tensor:
        """Targets ``(B, n_out)`` of raw-pixel images ``(B, 3, H, W)``."""
        return self.out(self.extractor(x))


def mlp(n_in: int, n_out: int) -> nn.Module:
    """Two hidden layers of 256 with ReLU, the inputs standardised by the caller."""
    return nn.Sequential(
        nn.Linear(n_in, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, n_out)
    )


def r2_scores(
    model: nn.Module, x: dict[str, NDArray] | NDArray, y: NDArray, train: NDArray, epochs: int, seed: int
) -> NDArray:
    """Train ``model`` (Adam, MSE on standardised targets) on ``train`` rows; R² per target on the rest."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean, std = y[train].mean(0), y[train].std(0) + 1e-9

    def batch(rows: NDArray) -> dict[str, torch.Tensor] | torch.Tensor:
        if isinstance(x, dict):
            return {k: torch.as_tensor(v[rows], dtype=torch.float32) for k, v in x.items()}
        return torch.as_tensor(x[rows], dtype=torch.float32)

    rows, test = np.flatnonzero(train), np.flatnonzero(~train)
    target = torch.as_tensor((y - mean) / std, dtype=torch.float32)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(epochs):
        for chunk in np.array_split(rng.permutation(rows), max(1, len(rows) // 256)):
            loss = nn.functional.mse_loss(model(batch(chunk)), target[chunk])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        pred = np.concatenate(
            [model(batch(c)).numpy() for c in np.array_split(test, max(1, len(test) // 4096))]
        )
    truth = target[test].numpy()
    return 1 - ((pred - truth) ** 2).sum(0) / (((truth - truth.mean(0)) ** 2).sum(0) + 1e-12)


def probe_seed(names: list[str], args: argparse.Namespace, seed: int) -> tuple[dict[str, list[float]], dict]:
    """One seed: its rollouts, its 70 / 30 split of the episodes and every probe's R² per target."""
    data = collect(args.envs, args.steps, args.episode_steps, seed)
    episodes = np.unique(data["episode"])
    held_out = np.random.default_rng(seed).permutation(episodes)[: round(0.3 * len(episodes))]
    train = ~np.isin(data["episode"], held_out)
    images = {k: v for k, v in data.items() if v.ndim == 4}
    scores = {}
    for name in names:
        if name in ("proprio", "proprio-stack"):
            x = data["proprio" if name == "proprio" else "stack"]
            x = (x - x[train].mean(0)) / (x[train].std(0) + 1e-6)
            model: nn.Module = mlp(x.shape[1], len(TARGETS))
        else:
            kind = name.removeprefix("pi:")
            x = images if name == "pi" else {k: keep_subimage(v, kind) for k, v in images.items()}
            model = PIProbe({k: v.shape[1:] for k, v in x.items()}, len(TARGETS))
        scores[name] = r2_scores(model, x, data["targets"], train, args.epochs, seed).tolist()
        values = ", ".join(f"{t} {v:.2f}" for t, v in zip(TARGETS, scores[name], strict=True))
        print(f"seed {seed} {name}: {values}", flush=True)
    size = {"episodes": len(episodes), "test_episodes": len(held_out), "test_samples": int((~train).sum())}
    return scores, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=4000, help="steps of each env")
    parser.add_argument("--episode-steps", type=int, default=100, help="steps of an episode (2 s at 50 Hz)")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[0, 1, 2])
    parser.add_argument("--models", default=",".join(MODELS), help="comma-separated")
    parser.add_argument("--json", type=Path, default=None, help="the seeds' records: written, resumed from")
    args = parser.parse_args()
    names = args.models.split(",")
    unknown = [n for n in names if n not in MODELS]
    if unknown:
        parser.error(f"unknown model {', '.join(unknown)}; expected one of {', '.join(MODELS)}")
    settings = {k: getattr(args, k) for k in ("envs", "steps", "episode_steps", "epochs", "models")}
    settings["targets"] = list(TARGETS)
    try:
        record = open_runs(args.json, settings) if args.json else {"settings": settings, "runs": []}
    except ValueError as error:
        parser.error(str(error))
    torch.set_num_threads(1)
    done = {r["seed"] for r in record["runs"]}
    for seed in (s for s in args.seeds if s not in done):
        scores, size = probe_seed(names, args, seed)
        run = {"seed": seed, "r2": scores, **size, "provenance": provenance()}
        if args.json:
            add_run(args.json, record, run)  # at once: a stop loses no finished seed
        else:
            record["runs"].append(run)
    runs = [r for r in record["runs"] if r["seed"] in args.seeds]
    sizes = ", ".join(f"{r['test_episodes']} of {r['episodes']}" for r in runs)
    print(f"\nR² on the held-out episodes (per seed: {sizes}), mean [95 % bootstrap interval] over seeds "
          f"{', '.join(str(r['seed']) for r in runs)}:\n")  # fmt: skip
    print("| observation | " + " | ".join(TARGETS) + " |\n|---|" + "---:|" * len(TARGETS))
    for name in names:
        cells = [
            interval_text(*mean_ci([r["r2"][name][t] for r in runs]), len(runs)) for t in range(len(TARGETS))
        ]
        print(f"| `{name}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
