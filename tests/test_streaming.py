"""The streaming encoder against the section-10 functions, and its contract: reset, push, errors, memory."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from pi_gym.encoding import PIEncoder, SignalGroup, triplet_pi
from pi_gym.encoding import _kernels as kernels

W = 10
LO, HI = np.array([-1.0, -2.0, 0.5]), np.array([1.0, 3.0, 2.5])


def encode_windows(x: np.ndarray, lo=LO, hi=HI, **kwargs) -> np.ndarray:
    """Stream windows ``x (N, 3, w)`` through the encoder: reset with the first sample, push the rest."""
    enc = PIEncoder([SignalGroup("s", lo, hi)], window=x.shape[-1], num_envs=len(x), **kwargs)
    out = enc.reset(x[:, :, 0])
    for i in range(1, x.shape[-1]):
        out = enc.push(x[:, :, i])
    return out["s"]


def window_families(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` windows of each family the encoder must get right, shape ``(6 n, 3, W)``."""
    t = np.arange(W, dtype=np.float64)
    scale = 10.0 ** rng.uniform(-9, 9, size=(n, 3, 1))
    offset = rng.normal(size=(n, 3, 1)) * 10.0 ** rng.uniform(-9, 9, size=(n, 3, 1))
    spike = np.zeros((n, 3, W))
    spike[np.arange(n), :, rng.integers(0, W, n)] = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(
        -9, 9, (n, 3)
    )
    return np.concatenate([
        rng.normal(size=(n, 3, W)) * scale,  # noise at every magnitude from 1e-9 to 1e9
        np.broadcast_to(offset, (n, 3, W)),  # constant windows
        offset + rng.normal(size=(n, 3, 1)) * scale * t,  # linear ramps
        spike + offset * (rng.random((n, 3, 1)) < 0.5),  # a single spike
        rng.normal(size=(n, 3, W)) * 50 + rng.choice([-1e3, 1e3], size=(n, 3, 1)),  # far outside the bounds
        np.round(rng.normal(size=(n, 3, W)) * 3) / 4,  # quantised values: many ties in the medians
    ])  # fmt: skip


@pytest.fixture(scope="module")
def agreement():
    rng = np.random.default_rng(1234)
    x = window_families(rng, 2000)  # 12,000 windows, 36,000 signals
    return triplet_pi(x, LO, HI).astype(int), encode_windows(x).astype(int)


@pytest.mark.parametrize(
    ("component", "rows", "cols"),
    [("slope", slice(0, W), slice(0, W)), ("spike", slice(0, W), slice(W, 2 * W)),
     ("polar", slice(W, 2 * W), slice(0, W)), ("cymatic", slice(W, 2 * W), slice(W, 2 * W))],
)  # fmt: skip
def test_fast_path_agrees_with_equations(agreement, component, rows, cols):
    reference, fast = agreement
    diff = np.abs(reference[..., rows, cols] - fast[..., rows, cols])
    assert len(reference) >= 10_000
    assert diff.max() <= 1, f"{component}: {np.sum(diff > 1)} pixels more than 1 apart"  # the spec's contract
    if component in ("slope", "spike", "polar"):  # their kernels compute what the equations do, exactly
        assert diff.max() == 0, f"{component}: {np.sum(diff > 0)} pixels differ"


def test_reset_gives_the_constant_window_image():
    sample = np.array([[0.3, -1.5, 2.0], [0.0, 0.0, 1.0]])
    enc = PIEncoder([SignalGroup("s", LO, HI)], window=W, num_envs=2)
    images = enc.reset(sample)["s"]
    np.testing.assert_array_equal(images, triplet_pi(np.repeat(sample[:, :, None], W, axis=-1), LO, HI))


def test_streaming_keeps_the_last_w_samples():
    rng = np.random.default_rng(0)
    stream = rng.normal(size=(37, 2, 3))
    enc = PIEncoder([SignalGroup("s", LO, HI)], window=W, num_envs=2)
    enc.reset(stream[0])
    for t in range(1, len(stream)):
        images = enc.push(stream[t])["s"]
        history = stream[max(0, t - W + 1) : t + 1]
        window = np.concatenate([np.repeat(stream[:1], W - len(history), axis=0), history])  # (W, 2, 3)
        np.testing.assert_array_equal(images, triplet_pi(window.transpose(1, 2, 0), LO, HI))
        # the windows themselves, (envs, W, features), oldest first: what a head of raw windows reads
        np.testing.assert_array_equal(enc.windows(), window.transpose(1, 0, 2))


def test_windows_by_hand_with_a_masked_reset_and_a_held_value():
    enc = PIEncoder([SignalGroup("s", LO, HI)], window=3, num_envs=2, nan_policy="hold")
    enc.reset(np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]))
    enc.push(np.array([[4.0, 5.0, 6.0], [1.0, 1.0, 1.0]]))
    enc.push(np.array([[7.0, np.nan, 9.0], [2.0, 2.0, 2.0]]), reset_mask=np.array([False, True]))
    assert enc.windows().tolist() == [
        [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 5.0, 9.0]],  # the NaN holds the last 5.0
        [[2.0, 2.0, 2.0]] * 3,  # restarted on its newest sample
    ]
    enc.windows()[0, 0, 0] = -1.0  # a copy: the history is untouched
    assert enc.windows()[0, 0, 0] == 1.0


def test_masked_reset_touches_only_masked_envs():
    rng = np.random.default_rng(3)
    enc = PIEncoder([SignalGroup("s", LO, HI)], window=W, num_envs=3)
    enc.reset(rng.normal(size=(3, 3)))
    for _ in range(W):
        before = enc.push(rng.normal(size=(3, 3)))["s"]
    fresh = rng.normal(size=(3, 3))
    after = enc.reset(fresh, mask=np.array([False, True, False]))["s"]
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(after[1], triplet_pi(np.repeat(fresh[1][:, None], W, axis=-1), LO, HI))


def test_push_with_reset_mask_restarts_only_those_histories():
    rng = np.random.default_rng(4)
    stream = rng.normal(size=(15, 2, 3))
    ref = PIEncoder([SignalGroup("s", LO, HI)], window=W, num_envs=2)
    auto = PIEncoder([SignalGroup("s", LO, HI)], window=W, num_envs=2)
    ref.reset(stream[0])
    auto.reset(stream[0])
    for t in range(1, 15):
        expected = ref.push(stream[t])["s"]
        if t == 8:
            expected[0] = ref.reset(stream[t], mask=np.array([True, False]))["s"][0]
        got = auto.push(stream[t], reset_mask=np.array([t == 8, False]))["s"]
        np.testing.assert_array_equal(got, expected)


def test_leg_grid_tiles_follow_the_morphology():
    rng = np.random.default_rng(5)
    lo = np.stack([LO] * 4).reshape(2, 2, 3)
    hi = np.stack([HI] * 4).reshape(2, 2, 3) + np.arange(4).reshape(2, 2, 1)
    groups = [SignalGroup("legs", lo, hi, grid=(2, 2)), SignalGroup("trunk", -5.0, 5.0)]
    enc = PIEncoder(groups, window=W, num_envs=2)
    stream = rng.normal(size=(W, 2, enc.n_features))
    enc.reset(stream[0])
    for t in range(1, W):
        images = enc.push(stream[t])
    windows = stream.transpose(1, 2, 0)  # (env, feature, time)
    assert images["legs"].shape == (2, 3, 4 * W, 4 * W) and images["trunk"].shape == (2, 3, 2 * W, 2 * W)
    for cell, (r, c) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):  # LF RF / LH RH
        tile = images["legs"][:, :, 2 * W * r : 2 * W * (r + 1), 2 * W * c : 2 * W * (c + 1)]
        np.testing.assert_array_equal(
            tile, triplet_pi(windows[:, 3 * cell : 3 * cell + 3], lo[r, c], hi[r, c])
        )
    np.testing.assert_array_equal(
        images["trunk"], triplet_pi(windows[:, 12:], -5.0 * np.ones(3), 5.0 * np.ones(3))
    )


def test_mapping_sample_equals_flat_sample():
    groups = [SignalGroup("legs", -1.0, 1.0, grid=(2, 2)), SignalGroup("trunk", -1.0, 1.0)]
    flat = np.linspace(-1, 1, 15)[None]
    a, b = PIEncoder(groups, window=4), PIEncoder(groups, window=4)
    a.reset(flat)
    b.reset({"legs": flat[:, :12].reshape(1, 2, 2, 3), "trunk": flat[:, 12:]})
    from_flat, from_mapping = (
        a.push(flat[:, ::-1]),
        b.push({"legs": flat[:, 14:2:-1], "trunk": flat[:, 2::-1]}),
    )
    for name in ("legs", "trunk"):
        np.testing.assert_array_equal(from_flat[name], from_mapping[name])


def test_same_inputs_same_images():
    rng = np.random.default_rng(6)
    x = rng.normal(size=(4, 3, W))
    np.testing.assert_array_equal(encode_windows(x), encode_windows(x.copy()))


def test_nan_raises_naming_group_and_channel_and_keeps_state():
    names = tuple(f"joint_pos/{leg}/{j}" for leg in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE"))
    groups = [
        SignalGroup("joint_pos", -1.0, 1.0, grid=(2, 2), channel_names=names),
        SignalGroup("gyro", -1.0, 1.0),
    ]
    enc = PIEncoder(groups, window=W, num_envs=2)
    enc.reset(np.zeros((2, 15)))
    good = enc.push(np.full((2, 15), 0.5))
    bad = np.full((2, 15), 0.25)
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"'joint_pos'.*'joint_pos/RF/HFE'.*environment 1"):
        enc.push(bad)
    bad[1, 4] = 0.25
    bad[0, 13] = np.inf
    with pytest.raises(ValueError, match=r"'gyro'.*'gyro\[1\]'.*environment 0"):
        enc.push(bad)
    with pytest.raises(ValueError, match=r"1e\+150"):
        enc.push(np.full((2, 15), 1e200))
    # the failed pushes changed nothing: the next push sees the same history as without them
    ref = PIEncoder(groups, window=W, num_envs=2)
    ref.reset(np.zeros((2, 15)))
    np.testing.assert_array_equal(ref.push(np.full((2, 15), 0.5))["gyro"], good["gyro"])
    after, expected = enc.push(np.full((2, 15), 0.1)), ref.push(np.full((2, 15), 0.1))
    for name in ("joint_pos", "gyro"):
        np.testing.assert_array_equal(after[name], expected[name])


def test_hold_policy_reuses_the_last_finite_value():
    rng = np.random.default_rng(7)
    stream = rng.normal(size=(12, 1, 3))
    held = stream.copy()
    stream[5, 0, 1] = np.nan
    stream[6, 0, 1] = -np.inf
    held[5, 0, 1] = held[6, 0, 1] = held[4, 0, 1]
    hold = PIEncoder([SignalGroup("s", LO, HI)], window=W, nan_policy="hold")
    clean = PIEncoder([SignalGroup("s", LO, HI)], window=W)
    hold.reset(stream[0])
    clean.reset(held[0])
    for t in range(1, 12):
        np.testing.assert_array_equal(hold.push(stream[t])["s"], clean.push(held[t])["s"])


def test_hold_policy_cannot_hold_at_reset():
    enc = PIEncoder([SignalGroup("s", LO, HI)], window=W, nan_policy="hold")
    with pytest.raises(ValueError, match="no history to hold"):
        enc.reset(np.array([[0.0, np.nan, 0.0]]))


def test_near_constant_signals_stay_clean():
    base = np.full((4, 3, W), 0.7)
    base[1] += 1e-15 * np.arange(W)
    base[2, :, 3] += 1e-300
    base[3] = 1e9 + np.arange(W) * 1e-7
    with np.errstate(all="raise"):
        fast = encode_windows(base)
        reference = triplet_pi(base, LO, HI)
    assert np.all(np.abs(fast.astype(int) - reference) <= 1)
    assert np.all(fast[:, :, :W, W:] == 128)  # spike quadrant of (near-)constant windows is neutral


def test_steady_state_push_allocates_only_its_output():
    groups = [SignalGroup("legs", -1.0, 1.0, grid=(2, 2)), SignalGroup("trunk", -1.0, 1.0)]
    enc = PIEncoder(groups, window=W, num_envs=8)
    sample = np.random.default_rng(8).normal(size=(8, 15))
    enc.reset(sample)
    for _ in range(3):
        enc.push(sample)
    output_bytes = sum(8 * int(np.prod(s)) for s in enc.image_shapes.values())
    tracemalloc.start()
    try:
        for _ in range(50):
            enc.push(sample)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < output_bytes + 4096, f"peak {peak} B for outputs of {output_bytes} B"


def test_sorting_network_sorts_every_zero_one_input():
    for n in range(1, 13):
        net = kernels.sorting_network(n)
        bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
        values = bits.astype(float)
        for i, j in net:
            lo, hi = np.minimum(values[:, i], values[:, j]), np.maximum(values[:, i], values[:, j])
            values[:, i], values[:, j] = lo, hi
        assert np.all(np.diff(values, axis=1) >= 0), n


def test_kernel_median_matches_numpy_with_ties():
    rng = np.random.default_rng(9)
    work = np.empty((2, 64))
    for n in range(1, 64):
        for values in (rng.normal(size=n), rng.integers(0, 3, size=n).astype(float)):
            assert kernels._median_of(values.copy(), n, work[0], work[1]) == np.median(values)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: PIEncoder([SignalGroup("s", 0.0, 1.0)], window=2), "window must be an integer >= 3"),
        (lambda: PIEncoder([SignalGroup("s", 0.0, 1.0)], num_envs=0), "num_envs"),
        (lambda: PIEncoder([SignalGroup("s", 0.0, 1.0)], nan_policy="zero"), "nan_policy"),
        (lambda: PIEncoder([SignalGroup("s", 0.0, 1.0)] * 2), "unique"),
        (lambda: PIEncoder([]), "non-empty"),
        (lambda: SignalGroup("s", 1.0, 0.0), "hi > lo"),
        (lambda: SignalGroup("s", 0.0, np.nan), "finite"),
        (lambda: SignalGroup("s", [0.0, 0.0], [1.0, 1.0]), r"broadcast to \(1, 1, 3\)"),
        (lambda: SignalGroup("s", 0.0, 1.0, grid=(0, 2)), "grid"),
        (lambda: SignalGroup("s", 0.0, 1.0, channel_names=("a", "b")), "3 signals, got 2"),
        (lambda: SignalGroup("", 0.0, 1.0), "name"),
    ],
)
def test_bad_configuration_raises(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_samples_raise():
    enc = PIEncoder([SignalGroup("s", 0.0, 1.0)], window=W, num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        enc.push(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"expected a sample of shape \(2, 3\).*got \(3,\)"):
        enc.reset(np.zeros(3))
    with pytest.raises(ValueError, match=r"boolean mask of shape \(2,\)"):
        enc.reset(np.zeros((2, 3)), mask=np.array([1, 0]))
    with pytest.raises(ValueError, match="groups"):
        enc.reset({"other": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="real-valued"):
        enc.reset(np.zeros((2, 3), dtype=complex))
    enc.reset(np.zeros((2, 3)), mask=np.array([True, False]))
    with pytest.raises(RuntimeError, match=r"environments \[1\]"):
        enc.push(np.zeros((2, 3)))
    enc.push(np.zeros((2, 3)), reset_mask=np.array([False, True]))  # env 1 starts here: fine
