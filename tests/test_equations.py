"""The section-10 functions against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from pi_gym.encoding import (
    cymatic,
    cymatic_grid,
    local_deviation,
    normalize,
    polar_distance,
    slope_blob,
    slope_dynamics,
    slope_features,
    spike_pattern,
    triplet_pi,
)


def test_normalize_maps_bounds_to_unit_interval_and_clips():
    np.testing.assert_array_equal(
        normalize([0.0, 2.5, 5.0, 10.0, 20.0, -7.0], 0.0, 10.0), [-1, -0.5, 0, 1, 1, -1]
    )


def test_normalize_broadcasts_one_bound_per_window():
    x = np.array([[0.0, 1.0], [0.0, 1.0]])
    out = normalize(x, [[0.0], [-1.0]], [[1.0], [1.0]])
    np.testing.assert_allclose(out, [[-1.0, 1.0], [0.0, 1.0]])


def test_polar_distance_reference_values():
    # pi-spec section 9: P = [[-1, -0.5, -1], [-0.5, 0.5, 0.5], [-1, 0.5, 1]]
    expected = np.array([[0, 64, 0], [64, 191, 191], [0, 191, 255]], dtype=np.uint8)
    np.testing.assert_array_equal(polar_distance([-1.0, 0.5, 1.0]), expected)


def test_polar_distance_diagonal_is_the_signal():
    xg = np.array([-1.0, -0.2, 0.6, 1.0])
    np.testing.assert_array_equal(np.diagonal(polar_distance(xg)), np.rint(255 * (xg + 1) / 2))


def test_slope_features_by_hand():
    # ramp: beta = 1, std = sqrt(1.25) -> beta_hat = 0.894, cx = floor(1.894 / 2 * 3) = 2; no jerk -> cy = 3
    assert tuple(int(v) for v in slope_features([0.0, 1.0, 2.0, 3.0])) == (2, 3, 2)
    # zigzag: slope 0 -> cx = 2; dx = +-1, |ddx| = 2 -> J = 2, std(dx) = 1 -> J_hat = 1 -> cy = 0;
    # peaks at 1 and 3 -> peak = clip(2 / 5 * 5) = 1 -> f = 8
    assert tuple(int(v) for v in slope_features([0.0, 1.0, 0.0, 1.0, 0.0])) == (2, 0, 8)
    # w = 10 ramps: beta_hat = +-sqrt(12/99) = +-0.348 -> cx = floor(1.348 * 4.5) = 6, floor(0.652 * 4.5) = 2
    assert int(slope_features(np.arange(10.0))[0]) == 6
    assert int(slope_features(np.arange(10.0)[::-1])[0]) == 2


def test_slope_blob_by_hand():
    # w = 3, sg = 0.48: A(0) = 1; A(1) = exp(-1/0.4608) (0.5 + 0.5 cos(2/0.48)) = 0.02766;
    # A(sqrt 2) = 0.01255 is the minimum -> edge pixels 255 * 0.01531 = 3.9 -> 4
    np.testing.assert_array_equal(slope_blob(1, 1, 2, 3), [[0, 4, 0], [4, 255, 4], [0, 4, 0]])


def test_constant_window_reference():
    # pi-spec section 9: spike all 128; blob at cx = floor((w-1)/2), cy = w-1, f = 2
    for w in (3, 10, 15):
        x = np.full(w, 3.7)
        np.testing.assert_array_equal(spike_pattern(x), np.full((w, w), 128))
        cx, cy, f = slope_features(x)
        assert (cx, cy, f) == ((w - 1) // 2, w - 1, 2)
        np.testing.assert_array_equal(slope_dynamics(x), slope_blob((w - 1) // 2, w - 1, 2, w))


def test_spike_pattern_single_spike_by_hand():
    # MAD(x) = 0 -> threshold = eps; gated upper entries D[0,2] = D[1,2] = 1, D[2,3] = -1 -> m = 1, MAD = eps.
    # Row 2 holds D[2, j] = -1 -> Z clipped to -3 -> 1; column 2 holds D[i, 2] = 1 -> Z = 0 -> 128.
    expected = np.full((4, 4), 128, dtype=np.uint8)
    expected[2] = [1, 1, 128, 1]
    np.testing.assert_array_equal(spike_pattern([0.0, 0.0, 1.0, 0.0]), expected)


def test_spike_pattern_alpha_gates_everything_out():
    x = np.array([0.0, 1.0, 0.5, 3.0, 0.2])
    assert np.all(spike_pattern(x, alpha=1e9) == 128)
    assert np.any(spike_pattern(x, alpha=1.0) != 128)


def test_local_deviation_by_hand():
    # x = 0..9: p10 = 0.9, p90 = 8.1, span 7.2 -> l = [0.54, 8.46]; mu = 9 -> d = [-0.94, -0.06]
    np.testing.assert_allclose(local_deviation(np.arange(10.0), 0.0, 18.0), [-0.94, -0.06])
    np.testing.assert_allclose(local_deviation(np.arange(10.0), 0.0, 18.0, margin=0.0), [-0.9, -0.1])
    # far outside the bounds clips to -1 / +1
    np.testing.assert_array_equal(local_deviation([-50.0, -40.0, -60.0], -1.0, 1.0), [-1.0, -1.0])
    np.testing.assert_array_equal(local_deviation([50.0, 40.0, 60.0], -1.0, 1.0), [1.0, 1.0])


def test_cymatic_by_hand():
    # u = [0, 0.5, 0.25, 0, 0.5, 0]: kr = 1, kt = 2.5, phr = pi/2, pht = 0, m = 0 -> C = cos(R) cos(2.5 theta)
    img = cymatic([-1.0, 0.0, -0.5, -1.0, 0.0, -1.0], 3)
    assert img[1, 1] == 255  # R = 0
    assert img[0, 1] == img[2, 1] == 79  # R = 1, theta = -+pi/2: cos(1) cos(1.25 pi) = -0.382
    assert img[1, 2] == 196  # R = 1, theta = 0: cos(1) = 0.540
    assert abs(int(img[1, 0]) - 128) <= 1  # C = 0 exactly: an exact half
    assert np.all(img[[0, 0, 2, 2], [0, 2, 0, 2]] == 0)  # corners lie outside the unit disk


def test_cymatic_amplitude_is_visible():
    q = np.array([0.3, -0.2, 0.1, 0.4, -1.0, 1.0])  # m = 1: C = a sin(kr R - kt theta)
    faint, strong = cymatic(q, 10), cymatic(np.where(np.arange(6) == 4, 1.0, q), 10)
    inside = cymatic_grid(10)[2]
    assert np.all(faint[inside] == 128)  # a = 0: C = 0, flat mid-grey inside the disk
    assert np.all(faint[~inside] == 0) and np.all(strong[~inside] == 0)
    assert strong[inside].max() > 240 and strong[inside].min() < 15


def test_triplet_pi_layout():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3, 10))
    lo, hi = np.array([-2.0, -1.0, -3.0]), np.array([2.0, 1.5, 3.0])
    pi = triplet_pi(x, lo, hi)
    assert pi.shape == (3, 20, 20) and pi.dtype == np.uint8
    np.testing.assert_array_equal(pi[:, :10, :10], slope_dynamics(x))
    np.testing.assert_array_equal(pi[:, :10, 10:], spike_pattern(x))
    np.testing.assert_array_equal(pi[:, 10:, :10], polar_distance(normalize(x, lo[:, None], hi[:, None])))
    q = local_deviation(x, lo[:, None], hi[:, None]).ravel()
    for k in range(3):
        np.testing.assert_array_equal(pi[k, 10:, 10:], cymatic(q, 10))


def test_padded_channel_is_a_constant_window_at_mu():
    # pi-spec section 6: a missing joint is a constant signal at mu, whose descriptor entries are 0
    np.testing.assert_array_equal(local_deviation(np.full(10, 0.25), -1.0, 1.5), [0.0, 0.0])


def test_batched_equals_window_by_window():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4, 5, 3, 10)) * 10.0 ** rng.integers(-3, 4, size=(4, 5, 3, 1))
    lo, hi = -np.ones(3), np.ones(3)
    batched = triplet_pi(x, lo, hi)
    for i in range(4):
        for j in range(5):
            np.testing.assert_array_equal(batched[i, j], triplet_pi(x[i, j], lo, hi))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: normalize([1.0, 2.0], 1.0, 1.0), "hi > lo"),
        (lambda: normalize([1.0, 2.0], 2.0, 1.0), "hi > lo"),
        (  # one line, naming the first bad entry and how many there are
            lambda: normalize([0.0], [[0, 0], [1, 0]], [[1, 1], [0, 1]]),
            r"^bounds need hi > lo everywhere, got lo=1\.0 and hi=0\.0 at \(1, 0\) \(1 of 4 entries\)$",
        ),
        (lambda: normalize([1.0, 2.0], np.nan, 1.0), "finite"),
        (lambda: slope_dynamics([0.0, np.inf, 1.0]), r"finite values with \|x\| <= 1e\+150, got inf"),
        (lambda: triplet_pi(np.full((3, 10), np.nan), -np.ones(3), np.ones(3)), r"finite values .*, got nan"),
        (lambda: normalize([1.0, 2.0], 0.0, np.inf), "finite"),
        (lambda: normalize(np.zeros((2, 4)), np.zeros(2), np.ones(2)), "broadcast"),
        (lambda: slope_dynamics([1.0, 2.0]), "at least 3 samples"),
        (lambda: spike_pattern(np.zeros(5), alpha=0.0), "alpha"),
        (lambda: polar_distance([0.0, 1.5]), r"\[-1, 1\]"),
        (lambda: local_deviation(np.zeros(5), 0.0, 1.0, margin=-0.1), "margin"),
        (lambda: cymatic(np.zeros(5), 10), r"\(\.\.\., 6\)"),
        (lambda: cymatic(np.full(6, 2.0), 10), r"\[-1, 1\]"),
        (lambda: triplet_pi(np.zeros((2, 10)), -np.ones(3), np.ones(3)), r"\(\.\.\., 3, w\)"),
        (lambda: triplet_pi(np.zeros((3, 10)), -np.ones(2), np.ones(2)), r"\(\.\.\., 3\)"),
    ],
)
def test_bad_input_raises_clear_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_error_shows_the_value_received():
    with pytest.raises(ValueError, match=r"lo=3\.0 and hi=1\.0"):
        normalize([0.0], 3.0, 1.0)
