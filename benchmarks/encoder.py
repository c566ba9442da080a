"""Speed of the streaming PI encoder against a per-window NumPy evaluation of the equations.

Prints a table (and with ``--json`` one JSON object on its last line). Everything runs on one CPU core:
the process pins itself to one core before NumPy or numba start.

    python benchmarks/encoder.py            # table
    python benchmarks/encoder.py --json     # table, then the figures as JSON
    python benchmarks/encoder.py --signal noise   # white-noise windows, the slowest case for the medians

Unit: one triplet PI, 3 x 20 x 20 (window 10). A quadruped's full observation is 18 of them: four leg
signals on a 2 x 2 leg grid and two trunk signals.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile

from measure import one_core, seconds_per_call

one_core()

import numpy as np  # noqa: E402

from pi_gym.encoding import (  # noqa: E402
    PIEncoder,
    SignalGroup,
    cymatic,
    local_deviation,
    normalize,
    polar_distance,
    slope_dynamics,
    spike_pattern,
    triplet_pi,
)
from pi_gym.synthetic import JOINT_POS_BOUNDS, JOINT_VEL_BOUNDS, trotting_joints  # noqa: E402

WINDOW = 10
BATCHES = (1, 8, 64, 256)
STEPS = 64  # distinct samples cycled through while timing

COLD_START = """
import time
t0 = time.perf_counter()
import numpy as np
from pi_gym.encoding import PIEncoder, SignalGroup
t1 = time.perf_counter()
enc = PIEncoder([SignalGroup("s", -1.0, 1.0)], window=10)
enc.reset(np.zeros((1, 3)))
enc.push(np.ones((1, 3)))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def joint_stream(signal: str, steps: int, num_envs: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and velocities ``(steps, num_envs, 4, 3)``: trot at random phases, or white noise."""
    rng = np.random.default_rng(0)
    if signal == "noise":
        return rng.normal(0.5, 1.0, (steps, num_envs, 4, 3)), rng.normal(0.0, 5.0, (steps, num_envs, 4, 3))
    q, qd = trotting_joints(steps + 500, noise=0.01)
    starts = rng.integers(0, 500, num_envs)
    index = starts[None, :] + np.arange(steps)[:, None]
    return q[index], qd[index]


def best_time(fn, samples: np.ndarray, seconds: float) -> float:
    """Best of three timings of ``fn(sample)`` cycling through ``samples``, in seconds per call."""
    cycle = itertools.cycle(samples)
    return seconds_per_call(lambda: fn(next(cycle)), seconds)


def bench_triplet(signal: str, num_envs: int, seconds: float) -> float:
    """Seconds per push of one triplet group (the LF joint positions) for ``num_envs`` environments."""
    lo, hi = JOINT_POS_BOUNDS
    q, _ = joint_stream(signal, STEPS + WINDOW, num_envs)
    samples = np.ascontiguousarray(q[:, :, 0, :])
    enc = PIEncoder([SignalGroup("joint_pos", lo, hi)], window=WINDOW, num_envs=num_envs)
    enc.reset(samples[0])
    for sample in samples[1:WINDOW]:
        enc.push(sample)
    return best_time(enc.push, samples[WINDOW:], seconds)


def bench_full(signal: str, seconds: float) -> float:
    """Seconds per push of one environment's full quadruped observation (18 triplet images)."""
    (pos_lo, pos_hi), (vel_lo, vel_hi) = JOINT_POS_BOUNDS, JOINT_VEL_BOUNDS
    groups = [
        SignalGroup("joint_pos", pos_lo, pos_hi, grid=(2, 2)),
        SignalGroup("joint_vel", vel_lo, vel_hi, grid=(2, 2)),
        SignalGroup("foot_pos", -0.5, 0.5, grid=(2, 2)),
        SignalGroup("foot_vel", -5.0, 5.0, grid=(2, 2)),
        SignalGroup("base_ang_vel", -5.0, 5.0),
        SignalGroup("base_lin_acc", -30.0, 30.0),
    ]
    q, qd = joint_stream(signal, STEPS + WINDOW, 1)
    legs = [q, qd, 0.1 * q, qd / 4]
    trunk = [qd[:, :, 0], 3 * q[:, :, 1]]
    samples = np.concatenate([s.reshape(len(q), 1, -1) for s in legs + trunk], axis=-1)
    enc = PIEncoder(groups, window=WINDOW, num_envs=1)
    enc.reset(samples[0])
    for sample in samples[1:WINDOW]:
        enc.push(sample)
    return best_time(enc.push, samples[WINDOW:], seconds)


def per_window_pi(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """One triplet PI from the equations applied to one window (one scalar signal) at a time."""
    w = x.shape[-1]
    image = np.empty((3, 2 * w, 2 * w), dtype=np.uint8)
    q = np.empty(6)
    for k in range(3):
        image[k, :w, :w] = slope_dynamics(x[k])
        image[k, :w, w:] = spike_pattern(x[k])
        image[k, w:, :w] = polar_distance(normalize(x[k], lo[k], hi[k]))
        q[2 * k : 2 * k + 2] = local_deviation(x[k], lo[k], hi[k])
    image[:, w:, w:] = cymatic(q, w)
    return image


def bench_naive(signal: str, seconds: float) -> tuple[float, float]:
    """Seconds per triplet image of the equations evaluated window by window, and triplet by triplet.

    The first is the straightforward evaluation: each sub-image function on one scalar signal's window, then
    the cymatic pattern of the triplet. The second calls :func:`triplet_pi` on one triplet (three windows
    batched in each NumPy call).
    """
    lo, hi = JOINT_POS_BOUNDS
    q, _ = joint_stream(signal, WINDOW, 64)
    windows = np.ascontiguousarray(q[:, :, 0, :].transpose(1, 2, 0))  # (64, 3, w)
    assert all(np.array_equal(per_window_pi(x, lo, hi), triplet_pi(x, lo, hi)) for x in windows[:4])
    per_window = best_time(lambda x: per_window_pi(x, lo, hi), windows, seconds)
    per_triplet = best_time(lambda x: triplet_pi(x, lo, hi), windows, seconds)
    return per_window, per_triplet


def compile_cost() -> tuple[float, float, float]:
    """Import time, and time to the first image with a cold and with a warm on-disk kernel cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [
            subprocess.run(
                [sys.executable, "-c", COLD_START], env=env, capture_output=True, text=True, check=True
            )
            for _ in range(2)
        ]
    (import_s, cold_s), (_, warm_s) = (map(float, r.stdout.split()) for r in runs)
    return import_s, cold_s, warm_s


def main() -> None:
    """Run every measurement, print the table and optionally the JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    parser.add_argument("--signal", choices=("trot", "noise"), default="trot", help="signals to encode")
    parser.add_argument("--seconds", type=float, default=1.0, help="timing budget per measurement")
    args = parser.parse_args()

    import_s, cold_s, warm_s = compile_cost()
    naive, naive_triplet = bench_naive(args.signal, args.seconds)
    per_call = {b: bench_triplet(args.signal, b, args.seconds) for b in BATCHES}
    full = bench_full(args.signal, args.seconds)
    us_per_image = {str(b): 1e6 * t / b for b, t in per_call.items()}

    cpu = platform.processor() or platform.machine()
    print(f"pi-gym encoder benchmark: window {WINDOW}, signal '{args.signal}', one core of {cpu}, "
          f"numpy {np.__version__}, python {platform.python_version()}")  # fmt: skip
    print()
    print(f"per-window NumPy evaluation: {1e6 * naive:.0f} us per triplet image; "
          f"triplet_pi on one triplet: {1e6 * naive_triplet:.0f} us")  # fmt: skip
    print()
    print("| batch (envs) | us per push | us per triplet image | vs per-window NumPy | vs triplet_pi |")
    print("|---:|---:|---:|---:|---:|")
    for b, t in per_call.items():
        per_image = t / b
        print(f"| {b} | {1e6 * t:.1f} | {1e6 * per_image:.2f} | {naive / per_image:.0f}x | "
              f"{naive_triplet / per_image:.0f}x |")  # fmt: skip
    print()
    print(f"full quadruped observation (18 triplet images), batch 1: {1e6 * full:.1f} us per push")
    print(f"import pi_gym.encoding: {import_s:.2f} s; first image with a cold kernel cache (compiles): "
          f"{cold_s:.2f} s; with the cache warm (a later process): {warm_s:.3f} s")  # fmt: skip
    if args.json:
        summary = {
            "us_per_image": us_per_image,
            "us_full_obs_batch1": 1e6 * full,
            "ratio_vs_naive_64": naive / per_call[64] * 64,
            "ratio_vs_triplet_numpy_64": naive_triplet / per_call[64] * 64,
            "naive_us_per_image": 1e6 * naive,
            "triplet_numpy_us_per_image": 1e6 * naive_triplet,
            "first_call_s": {"cold_cache": cold_s, "warm_cache": warm_s},
            "signal": args.signal,
        }
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
