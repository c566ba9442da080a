"""Property tests: any finite input gives uint8 images of the exact shape, deterministically, silently."""

from __future__ import annotations

import warnings

import hypothesis.extra.numpy as hnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pi_gym.encoding import MAX_ABS, PIEncoder, SignalGroup, triplet_pi

finite = st.floats(min_value=-MAX_ABS, max_value=MAX_ABS, allow_nan=False, allow_subnormal=True)
# values a robot could plausibly report, mixed with zeros and repeats to exercise ties and constant windows
mixed = st.one_of(finite, st.sampled_from([0.0, 1.0, -1.0, 1e-300]), st.floats(-10, 10))


@st.composite
def bounds(draw):
    lo = draw(st.floats(-1e6, 1e6))
    span = draw(st.floats(1e-6, 1e6))
    return lo, lo + span


@st.composite
def windows(draw):
    w = draw(st.integers(3, 16))
    n = draw(st.integers(1, 4))
    return draw(hnp.arrays(np.float64, (n, 3, w), elements=mixed))


def strict():
    """Turn every warning and every overflow, invalid operation or division by zero into an error.

    Underflow to zero (of squares of tiny deviations) is exact enough and silent by NumPy's default.
    """
    warnings.simplefilter("error")
    return np.errstate(over="raise", invalid="raise", divide="raise", under="ignore")


@settings(max_examples=150, deadline=None)
@given(x=windows(), b=bounds())
def test_equations_any_finite_input(x, b):
    lo, hi = np.full(3, b[0]), np.full(3, b[1])
    with warnings.catch_warnings(), strict():
        first = triplet_pi(x, lo, hi)
        second = triplet_pi(x.copy(), lo, hi)
    assert first.dtype == np.uint8
    assert first.shape == (x.shape[0], 3, 2 * x.shape[-1], 2 * x.shape[-1])
    np.testing.assert_array_equal(first, second)


@settings(max_examples=100, deadline=None)
@given(x=windows(), b=bounds())
def test_encoder_any_finite_input(x, b):
    n, _, w = x.shape
    images = []
    for _ in range(2):
        enc = PIEncoder([SignalGroup("s", b[0], b[1])], window=w, num_envs=n)
        with warnings.catch_warnings(), strict():
            out = enc.reset(x[:, :, 0])["s"]
            for i in range(1, w):
                out = enc.push(x[:, :, i])["s"]
        images.append(out)
    assert images[0].dtype == np.uint8
    assert images[0].shape == (n, 3, 2 * w, 2 * w)
    np.testing.assert_array_equal(images[0], images[1])
