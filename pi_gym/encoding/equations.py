"""The Proprioceptive Image equations as plain, batched NumPy functions.

These functions are the readable statement of the encoding (``docs/encoding.md``) and the oracle that every
faster path is tested against. Each one works on any number of leading dimensions: a window ``x`` of shape
``(..., w)`` holds ``w`` samples of one scalar signal, oldest first.

All arithmetic is float64. Values with ``|x| > 1e150`` are outside the supported range (their squares would
overflow); the streaming encoder rejects them with a clear error.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

EPS = 1e-6
"""Numerical-stability constant of the slope, spike and jerk normalizations."""

MAX_ABS = 1e150
"""Largest magnitude of a signal value or bound that the encoding supports."""

PERCENTILES = (10.0, 90.0)
"""Percentiles of a window that estimate its local range (global-aware local shift)."""


def _window(x: ArrayLike, min_len: int = 3) -> NDArray[np.float64]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim < 1 or x.shape[-1] < min_len:
        raise ValueError(
            f"expected a window of at least {min_len} samples along the last axis, got shape {x.shape}"
        )
    if not np.all(np.abs(x) <= MAX_ABS):  # NaN, infinity or beyond what the encoding supports
        bad = float(x[~(np.abs(x) <= MAX_ABS)].flat[0])
        raise ValueError(f"expected finite values with |x| <= {MAX_ABS:g}, got {bad!r}")
    return x


def check_bounds(lo: ArrayLike, hi: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate global bounds and return them as float64 arrays broadcast to one shape.

    Args:
        lo: Lower global bound(s).
        hi: Upper global bound(s), broadcastable against ``lo``.

    Returns:
        ``(lo, hi)`` as float64 arrays of their common shape.

    Raises:
        ValueError: If a bound is non-finite or beyond ``MAX_ABS``, if ``hi <= lo`` anywhere, or if the
            two are so close that their midpoint cannot be told apart from them.
    """
    try:
        lo_a, hi_a = np.broadcast_arrays(np.asarray(lo, np.float64), np.asarray(hi, np.float64))
    except ValueError:
        raise ValueError(
            f"bounds lo and hi must broadcast to one shape, got shapes {np.shape(lo)} and {np.shape(hi)}"
        ) from None
    for name, b in (("lo", lo_a), ("hi", hi_a)):
        if not np.all(np.abs(b) <= MAX_ABS):
            raise ValueError(f"bound {name} must be finite with |{name}| <= {MAX_ABS:g}, got {name}={b}")
    if np.any(hi_a <= lo_a):
        raise ValueError(f"bounds need hi > lo everywhere, got {_where(hi_a <= lo_a, lo_a, hi_a)}")
    mu = (lo_a + hi_a) / 2
    if not np.all((lo_a < mu) & (mu < hi_a)):
        bad = ~((lo_a < mu) & (mu < hi_a))
        raise ValueError(f"bounds are too close to resolve their midpoint, got {_where(bad, lo_a, hi_a)}")
    return lo_a, hi_a


def _where(bad: NDArray[np.bool_], lo: NDArray[np.float64], hi: NDArray[np.float64]) -> str:
    """Where ``bad`` holds, in one line: ``lo=1.0 and hi=-1.0 at (0, 1) (3 of 6 entries)``."""
    at = tuple(int(i) for i in np.argwhere(bad)[0])
    return f"lo={float(lo[at])!r} and hi={float(hi[at])!r} at {at} ({int(bad.sum())} of {bad.size} entries)"


def _bounds_for(x: NDArray[np.float64], lo: ArrayLike, hi: ArrayLike) -> tuple[NDArray, NDArray]:
    lo_a, hi_a = check_bounds(lo, hi)
    try:
        shape = np.broadcast_shapes(lo_a.shape, x[..., :1].shape)
    except ValueError:
        raise ValueError(
            f"bounds of shape {lo_a.shape} do not broadcast against x[..., :1] of shape {x[..., :1].shape}; "
            "give one bound per window with a trailing axis of length 1"
        ) from None
    if shape != x[..., :1].shape:
        raise ValueError(
            f"bounds of shape {lo_a.shape} would broadcast windows {x.shape[:-1]} to {shape[:-1]}"
        )
    return np.broadcast_to(lo_a, shape), np.broadcast_to(hi_a, shape)


def _to_uint8(a: NDArray[np.float64]) -> NDArray[np.uint8]:
    return np.rint(255.0 * np.clip(a, 0.0, 1.0)).astype(np.uint8)


def normalize(x: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    r"""Globally normalize a window to [-1, 1] with the signal's global bounds (eq. 1).

    .. math:: x^g = \mathrm{clip}\left(\frac{(x - hi) + (x - lo)}{hi - lo}, -1, 1\right)

    Args:
        x: Windows, shape ``(..., w)``.
        lo: Lower global bound, broadcastable against ``x[..., :1]`` (a scalar, or shape ``(..., 1)``).
        hi: Upper global bound, same shape rules as ``lo``.

    Returns:
        float64 array of shape ``(..., w)`` with values in [-1, 1]; values outside the bounds clip.

    Example:
        >>> normalize([0.0, 5.0, 10.0, 20.0], 0.0, 10.0)
        array([-1.,  0.,  1.,  1.])
    """
    x = _window(x, min_len=1)
    lo_a, hi_a = _bounds_for(x, lo, hi)
    return np.clip(((x - hi_a) + (x - lo_a)) / (hi_a - lo_a), -1.0, 1.0)


def slope_blob(cx: ArrayLike, cy: ArrayLike, f: ArrayLike, w: int) -> NDArray[np.uint8]:
    r"""Render the slope-dynamics pattern: a Gaussian blob at ``(cx, cy)`` with ripples of frequency ``f``.

    .. math:: A = e^{-R^2 / 2\sigma_g^2}\,\left(0.5 + 0.5\cos(f R / \sigma_g)\right), \quad
              R_{r,c} = \sqrt{(c - c_x)^2 + (r - c_y)^2}, \quad \sigma_g = w / 6.25

    ``A`` is min-max normalized over the image (all zeros if it is flat) and scaled to uint8.

    Args:
        cx: Blob column(s), integers in ``[0, w - 1]``.
        cy: Blob row(s), same shape as ``cx``.
        f: Ripple frequency, integers in ``[2, 8]``, same shape as ``cx``.
        w: Window length (image side).

    Returns:
        uint8 array of shape ``(..., w, w)``.

    Example:
        >>> slope_blob(1, 1, 2, 3)[1, 1]  # the centre is the brightest pixel
        np.uint8(255)
    """
    cx, cy, f = (np.asarray(v, dtype=np.float64) for v in (cx, cy, f))
    grid = np.arange(w, dtype=np.float64)
    dc = grid - cx[..., None]
    dr = grid - cy[..., None]
    radius = np.sqrt(dc[..., None, :] ** 2 + dr[..., :, None] ** 2)
    sg = w / 6.25
    a = np.exp(-(radius**2) / (2 * sg**2)) * (0.5 + 0.5 * np.cos(f[..., None, None] * radius / sg))
    a_min = a.min(axis=(-2, -1), keepdims=True)
    span = a.max(axis=(-2, -1), keepdims=True) - a_min
    flat = span == 0
    return _to_uint8(np.where(flat, 0.0, (a - a_min) / np.where(flat, 1.0, span)))


def slope_features(x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Blob column ``cx``, row ``cy`` and ripple frequency ``f`` of the slope-dynamics image.

    ``cx`` follows the least-squares slope normalized by the window's standard deviation, ``cy`` the mean
    absolute jerk normalized by the deviation of the first difference (zero jerk: bottom row), and ``f`` the
    density of strict local maxima.

    Args:
        x: Windows, shape ``(..., w)``, ``w >= 3``.

    Returns:
        Three int64 arrays of shape ``(...)``.

    Example:
        >>> [int(v) for v in slope_features([0.0, 1.0, 2.0, 3.0])]  # a ramp: right of centre, no jerk
        [2, 3, 2]
    """
    x = _window(x)
    w = x.shape[-1]
    t = np.arange(w, dtype=np.float64)
    tc = t - t.mean()
    xc = x - x.mean(axis=-1, keepdims=True)
    beta = np.sum(tc * xc, axis=-1) / np.sum(tc * tc)
    beta_hat = np.clip(beta / (x.std(axis=-1) + EPS), -1.0, 1.0)
    dx = np.diff(x, axis=-1)
    jerk = np.sum(np.abs(np.diff(dx, axis=-1)), axis=-1) / (w - 2)
    jerk_hat = np.clip(jerk / (dx.std(axis=-1) + EPS), 0.0, 1.0)
    mid = x[..., 1:-1]
    peaks = np.sum((x[..., :-2] < mid) & (mid > x[..., 2:]), axis=-1)
    peak = np.clip(peaks / w * 5, 0.0, 1.0)
    f = 2 + np.floor(6 * peak)
    cx = np.floor((beta_hat + 1) / 2 * (w - 1))
    cy = np.floor((1 - jerk_hat) * (w - 1))
    return cx.astype(np.int64), cy.astype(np.int64), f.astype(np.int64)


def slope_dynamics(x: ArrayLike) -> NDArray[np.uint8]:
    r"""Slope-dynamics sub-image: slope, jerk and peak density drawn as a rippled Gaussian blob.

    .. math:: c_x = \lfloor \tfrac{\hat\beta + 1}{2}(w-1) \rfloor, \quad
              c_y = \lfloor (1 - \hat J)(w-1) \rfloor, \quad f = 2 + \lfloor 6\,\mathrm{peak} \rfloor

    with :math:`\hat\beta = \mathrm{clip}(\beta / (\sigma(x) + \epsilon), -1, 1)` (least-squares slope),
    :math:`\hat J = \mathrm{clip}(\frac{1}{w-2}\sum|\Delta^2 x| / (\sigma(\Delta x) + \epsilon), 0, 1)`
    and :math:`\mathrm{peak} = \mathrm{clip}(5\,\#\mathrm{peaks} / w, 0, 1)`; see :func:`slope_blob`.

    Args:
        x: Windows, shape ``(..., w)``, ``w >= 3``.

    Returns:
        uint8 array of shape ``(..., w, w)``.

    Example:
        >>> img = slope_dynamics(np.zeros(10))  # a constant window: blob at column 4, bottom row
        >>> np.unravel_index(img.argmax(), img.shape)
        (np.int64(9), np.int64(4))
    """
    x = _window(x)
    cx, cy, f = slope_features(x)
    return slope_blob(cx, cy, f, x.shape[-1])


def _masked_median(values: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Median of ``values[mask]`` along the last axis; 0 where nothing is masked."""
    count = mask.sum(axis=-1)
    ordered = np.sort(np.where(mask, values, np.inf), axis=-1)
    low = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[..., None], axis=-1)[..., 0]
    high = np.take_along_axis(ordered, (count // 2)[..., None], axis=-1)[..., 0]
    return np.where(count > 0, (low + high) / 2.0, 0.0)


def spike_pattern(x: ArrayLike, alpha: float = 1.0) -> NDArray[np.uint8]:
    r"""Spike-pattern sub-image: robust z-scores of the pairwise differences that pass a MAD gate.

    .. math:: \Delta_{ij} = x_j - x_i, \quad M = |\Delta| > \alpha\,(\mathrm{MAD}(x) + \epsilon), \quad
              Z = \mathrm{clip}\left(\frac{\Delta - m_\Delta}{\mathrm{MAD}_\Delta + \epsilon}, -3, 3\right)

    where :math:`m_\Delta` and :math:`\mathrm{MAD}_\Delta` are the median and the median absolute deviation
    of the gated strictly-upper entries. Pixels are ``round(128 + 127 Z / 3)`` where gated, 128 elsewhere
    (all 128 when no upper entry passes the gate).

    Args:
        x: Windows, shape ``(..., w)``, ``w >= 3``.
        alpha: Gate sensitivity, ``> 0``.

    Returns:
        uint8 array of shape ``(..., w, w)``.

    Example:
        >>> spike_pattern([0.0, 0.0, 1.0, 0.0])[2]  # row 2: differences from the spike
        array([  1,   1, 128,   1], dtype=uint8)
    """
    x = _window(x)
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a finite number > 0, got {alpha!r}")
    w = x.shape[-1]
    diff = x[..., None, :] - x[..., :, None]
    med = np.median(x, axis=-1, keepdims=True)
    threshold = alpha * (np.median(np.abs(x - med), axis=-1) + EPS)
    gate = np.abs(diff) > threshold[..., None, None]
    rows, cols = np.triu_indices(w, k=1)
    upper, upper_gate = diff[..., rows, cols], gate[..., rows, cols]
    m_d = _masked_median(upper, upper_gate)
    mad_d = _masked_median(np.abs(upper - m_d[..., None]), upper_gate) + EPS
    z = np.clip((diff - m_d[..., None, None]) / mad_d[..., None, None], -3.0, 3.0)
    return np.where(gate, np.rint(128.0 + (127.0 / 3.0) * z), 128.0).astype(np.uint8)


def polar_distance(xg: ArrayLike) -> NDArray[np.uint8]:
    r"""Polar-distance sub-image: a Gramian angular field with the normalized signal on its diagonal.

    .. math:: \phi = \arccos(x^g), \quad P_{ij} = \cos(\phi_i + \phi_j)\ (i \ne j), \quad P_{ii} = x^g_i

    Pixels are the uint8 of :math:`(P + 1) / 2`.

    Args:
        xg: Globally normalized windows (see :func:`normalize`), shape ``(..., w)``, values in [-1, 1].

    Returns:
        uint8 array of shape ``(..., w, w)``.

    Example:
        >>> polar_distance([-1.0, 0.5, 1.0])
        array([[  0,  64,   0],
               [ 64, 191, 191],
               [  0, 191, 255]], dtype=uint8)
    """
    xg = _window(xg, min_len=1)
    if not np.all(np.abs(xg) <= 1.0):
        raise ValueError(f"polar_distance expects normalized values in [-1, 1] (see normalize), got {xg}")
    # cos(arccos xi + arccos xj), expanded: the same value without arccos's rounding, which turns an exact
    # half (a midpoint beside a bound: 127.5) into 127.49999999999997
    root = np.sqrt(1.0 - xg * xg)
    p = xg[..., :, None] * xg[..., None, :] - root[..., :, None] * root[..., None, :]
    diag = np.arange(xg.shape[-1])
    p[..., diag, diag] = xg
    return _to_uint8((p + 1) / 2)


def local_deviation(x: ArrayLike, lo: ArrayLike, hi: ArrayLike, margin: float = 0.05) -> NDArray[np.float64]:
    r"""Where the window's local range sits inside the global range: ``[d_min, d_max]`` in [-1, 1].

    .. math:: l_{min} = p_{10} - m\,(p_{90} - p_{10}), \quad l_{max} = p_{90} + m\,(p_{90} - p_{10}), \\
              d_{min} = \frac{l_{min} - \mu}{|\mu - lo|}, \quad d_{max} = \frac{l_{max} - \mu}{|\mu - hi|},
              \quad \mu = \frac{lo + hi}{2}

    each clipped to [-1, 1], with ``p10, p90`` the linearly interpolated percentiles of the raw window.

    Args:
        x: Windows, shape ``(..., w)``.
        lo: Lower global bound, broadcastable against ``x[..., :1]``.
        hi: Upper global bound, same shape rules as ``lo``.
        margin: Widening of the percentile range, as a fraction of it, ``>= 0``.

    Returns:
        float64 array of shape ``(..., 2)``.

    Example:
        >>> local_deviation([5.0, 5.0, 5.0], 0.0, 10.0)  # constant at the midpoint
        array([0., 0.])
    """
    x = _window(x, min_len=1)
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
    lo_a, hi_a = (b[..., 0] for b in _bounds_for(x, lo, hi))
    p_low, p_high = np.percentile(x, PERCENTILES, axis=-1)
    span = p_high - p_low
    mu = (lo_a + hi_a) / 2
    d_min = np.clip((p_low - margin * span - mu) / np.abs(mu - lo_a), -1.0, 1.0)
    d_max = np.clip((p_high + margin * span - mu) / np.abs(mu - hi_a), -1.0, 1.0)
    return np.stack([d_min, d_max], axis=-1)


def cymatic_grid(w: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Polar grid of the cymatic sub-image: clipped radius, angle and the unit-disk mask, each ``(w, w)``.

    Example:
        >>> radius, angle, inside = cymatic_grid(3)
        >>> inside.astype(int)
        array([[0, 1, 0],
               [1, 1, 1],
               [0, 1, 0]])
    """
    if int(w) != w or w < 1:
        raise ValueError(f"window length must be a positive integer, got {w!r}")
    axis = np.linspace(-1.0, 1.0, int(w))
    gx, gy = np.meshgrid(axis, axis)
    radius = np.sqrt(gx**2 + gy**2)
    return np.clip(radius, 0.0, 1.0), np.arctan2(gy, gx), radius <= 1.0


def cymatic(q: ArrayLike, w: int) -> NDArray[np.uint8]:
    r"""Global-aware local shift sub-image: a cymatic pattern driven by a triplet's descriptor ``q``.

    With :math:`u = (q + 1) / 2`: :math:`k_r = 1 + 3u_0`, :math:`k_t = 1 + 3u_1`, :math:`\phi_r = 2\pi u_2`,
    :math:`\phi_t = 2\pi u_3`, :math:`a = u_4`, :math:`m = u_5`, and on a polar grid over [-1, 1]^2

    .. math:: C = (1 - m)\sin(k_r R + \phi_r)\cos(k_t \theta + \phi_t) + m\,a\,\sin(k_r R - k_t \theta)

    Pixels are the uint8 of :math:`(C + 1) / 2` inside the unit disk and 0 outside it.

    Args:
        q: Descriptors ``[d_min_a, d_max_a, d_min_b, d_max_b, d_min_c, d_max_c]``, shape ``(..., 6)``, values
            in [-1, 1] (see :func:`local_deviation`).
        w: Window length (image side).

    Returns:
        uint8 array of shape ``(..., w, w)``.

    Example:
        >>> cymatic([0.0, 0.2, -0.5, 1.0, 0.0, -1.0], 3)  # m = 0: C = sin(k_r R + pi/2) cos(k_t theta + 2 pi)
        array([[  0, 159,   0],
               [210, 255,  25],
               [  0, 159,   0]], dtype=uint8)
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != 6:
        raise ValueError(f"expected descriptors of shape (..., 6), got shape {q.shape}")
    if not np.all(np.abs(q) <= 1.0):
        raise ValueError(f"descriptor values must lie in [-1, 1], got {q}")
    radius, angle, inside = cymatic_grid(w)
    u = (q + 1) / 2
    kr, kt, phr, pht, amp, mix = (u[..., k, None, None] for k in range(6))
    kr, kt, phr, pht = 1 + 3 * kr, 1 + 3 * kt, 2 * np.pi * phr, 2 * np.pi * pht
    c1 = np.sin(kr * radius + phr) * np.cos(kt * angle + pht)
    c2 = np.sin(kr * radius - kt * angle)
    c = (1 - mix) * c1 + mix * amp * c2
    return np.where(inside, _to_uint8((c + 1) / 2), 0).astype(np.uint8)


def triplet_pi(
    x: ArrayLike, lo: ArrayLike, hi: ArrayLike, alpha: float = 1.0, margin: float = 0.05
) -> NDArray[np.uint8]:
    """One triplet Proprioceptive Image, ``3 x 2w x 2w``: channel ``k`` holds signal ``k`` of the triplet.

    Quadrants: slope dynamics (top left), spike pattern (top right), polar distance (bottom left) and the
    triplet's cymatic pattern, the same in all three channels (bottom right).

    Args:
        x: Windows of the three signals, shape ``(..., 3, w)``, ``w >= 3``.
        lo: Lower global bounds, shape ``(..., 3)`` or ``(3,)``.
        hi: Upper global bounds, same shape rules as ``lo``.
        alpha: Spike-gate sensitivity (see :func:`spike_pattern`).
        margin: Local-range widening (see :func:`local_deviation`).

    Returns:
        uint8 array of shape ``(..., 3, 2w, 2w)``.

    Example:
        >>> pi = triplet_pi(np.zeros((3, 10)), lo=[-1, -1, -1], hi=[1, 1, 1])
        >>> pi.shape, pi.dtype
        ((3, 20, 20), dtype('uint8'))
    """
    x = _window(x)
    if x.ndim < 2 or x.shape[-2] != 3:
        raise ValueError(f"expected windows of a triplet, shape (..., 3, w), got shape {x.shape}")
    lo_a, hi_a = check_bounds(lo, hi)
    if lo_a.ndim < 1 or lo_a.shape[-1] != 3:
        raise ValueError(f"expected bounds of shape (..., 3) or (3,), got shape {lo_a.shape}")
    w = x.shape[-1]
    lo_a, hi_a = lo_a[..., None], hi_a[..., None]
    out = np.empty((*x.shape[:-2], 3, 2 * w, 2 * w), dtype=np.uint8)
    out[..., :w, :w] = slope_dynamics(x)
    out[..., :w, w:] = spike_pattern(x, alpha)
    out[..., w:, :w] = polar_distance(normalize(x, lo_a, hi_a))
    q = local_deviation(x, lo_a, hi_a, margin)
    out[..., w:, w:] = cymatic(q.reshape(*q.shape[:-2], 6), w)[..., None, :, :]
    return out
