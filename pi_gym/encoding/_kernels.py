"""Numba kernels of the streaming encoder: the equations of :mod:`~pi_gym.encoding.equations`, fused.

One call of :func:`encode` turns the current window of every channel of every environment into its slope,
spike and polar quadrants and every triplet's cymatic quadrant, written straight into the output images.
Work buffers are allocated once by the caller, so a call allocates nothing. The slope-dynamics blob depends
only on ``(cx, cy, f)``, so its images come from a table rendered by :func:`~.equations.slope_blob`.

Kernels are compiled on first use and cached on disk (``cache=True``), so later processes load them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .equations import EPS, MAX_ABS


@njit(cache=True, nogil=True)
def store(hist, start, sample, mode, hold):  # pragma: no cover - compiled
    """Write one sample per environment into the doubled ring buffer ``hist`` of shape ``(B, D, 2w)``.

    ``mode[b]`` is 0 (leave env ``b`` alone), 1 (append: overwrite the oldest slot ``start``) or 2 (fill the
    whole history). A value is valid when ``|v| <= MAX_ABS`` (so NaN and inf are not). Invalid values abort
    the call before anything is written, unless ``hold`` is set and the env appends, in which case the
    channel's newest value is reused. Returns -1, or the flat index ``b * D + c`` of the first invalid value.
    """
    n_env, n_chan = sample.shape
    w = hist.shape[2] // 2
    newest = (start + w - 1) % w
    for b in range(n_env):
        if mode[b] == 0:
            continue
        for c in range(n_chan):
            if not abs(sample[b, c]) <= MAX_ABS and (mode[b] == 2 or not hold):
                return b * n_chan + c
    for b in range(n_env):
        m = mode[b]
        if m == 0:
            continue
        for c in range(n_chan):
            v = sample[b, c]
            if m == 2:
                hist[b, c, :] = v
            else:
                if not abs(v) <= MAX_ABS:
                    v = hist[b, c, newest]
                hist[b, c, start] = v
                hist[b, c, start + w] = v
    return -1


def sorting_network(n: int) -> np.ndarray:
    """Comparators ``(i, j)``, ``i < j``, of Batcher's merge exchange (Knuth, TAOCP 5.2.2, Algorithm M).

    Applied in order, each putting the smaller value at ``i``, they sort any ``n`` values without a branch
    that depends on the data: fast for the short windows, where insertion sort mispredicts.
    """
    pairs: list[tuple[int, int]] = []
    t = max(1, (n - 1).bit_length())
    p = 1 << (t - 1)
    while p > 0:
        q, r, d = 1 << (t - 1), 0, p
        while True:
            pairs.extend((i, i + d) for i in range(n - d) if i & p == r)
            if q == p:
                break
            d, q, r = q - p, q >> 1, p
        p >>= 1
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


@njit(cache=True, nogil=True, inline="always")
def _network_sort(a, network):  # pragma: no cover - compiled
    for c in range(network.shape[0]):
        i, j = network[c, 0], network[c, 1]
        u, v = a[i], a[j]
        a[i] = min(u, v)
        a[j] = max(u, v)


@njit(cache=True, nogil=True, inline="always")
def _median_of(a, n, low, high):  # pragma: no cover - compiled
    """Median of ``a[:n]`` (mean of the two middle values for even ``n``); ``low``, ``high`` are work space.

    Quickselect of the upper middle value: each round copies every value to both ``low`` and ``high`` and
    advances the end of the one it belongs to, so no jump depends on the data until the round picks a side.
    The lower middle value is then the largest value below the upper one (or the upper one itself on a tie).
    """
    k = n // 2
    src, m, rank = a, n, k
    upper = a[0]
    while True:
        if m == 1:
            upper = src[0]
            break
        p0, p1, p2 = src[0], src[m // 2], src[m - 1]
        pivot = max(min(p0, p1), min(max(p0, p1), p2))
        n_low = 0
        n_high = 0
        for i in range(m):
            v = src[i]
            low[n_low] = v
            high[n_high] = v
            n_low += v < pivot
            n_high += v > pivot
        if rank < n_low:
            src, m = low, n_low
        elif rank < m - n_high:
            upper = pivot
            break
        else:
            src, m, rank = high, n_high, rank - (m - n_high)
    if n % 2 == 1:
        return upper
    below = 0
    lower = -np.inf
    for i in range(n):
        v = a[i]
        below += v < upper
        lower = max(lower, v if v < upper else -np.inf)
    if below < k:  # the lower middle value ties with the upper one
        lower = upper
    return (lower + upper) / 2.0


_INV_HALF_PI = 2 / math.pi
_HALF_PI_HI = 1.5707963267341256  # pi / 2 split in two for an exact range reduction (fdlibm)
_HALF_PI_LO = 6.077100506506192e-11
# Taylor coefficients in r^2, highest order first: truncation error below 5e-17 on [-pi/4, pi/4]
_SIN_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(7, -1, -1))
_COS_TAYLOR = tuple((-1) ** k / math.factorial(2 * k) for k in range(8, -1, -1))


@njit(cache=True, nogil=True, inline="always")
def _sincos(a):  # pragma: no cover - compiled
    """``(sin(a), cos(a))`` to within 3e-16 for the moderate arguments of the cymatic pattern.

    Range reduction by multiples of pi/2, then Taylor polynomials on [-pi/4, pi/4]; being plain arithmetic,
    a loop of them vectorises, which libm calls do not.
    """
    n = np.floor(a * _INV_HALF_PI + 0.5)
    r = (a - n * _HALF_PI_HI) - n * _HALF_PI_LO
    r2 = r * r
    s = 0.0
    for coef in _SIN_TAYLOR:
        s = s * r2 + coef
    s *= r
    c = 0.0
    for coef in _COS_TAYLOR:
        c = c * r2 + coef
    quadrant = int(n) & 3
    sin_a = s if quadrant & 1 == 0 else c
    cos_a = c if quadrant & 1 == 0 else s
    sin_a = sin_a if quadrant < 2 else -sin_a
    cos_a = cos_a if quadrant == 0 or quadrant == 3 else -cos_a
    return sin_a, cos_a


@njit(cache=True, nogil=True, inline="always")
def _lerp(a, b, t):  # pragma: no cover - compiled
    # numpy's linear interpolation between order statistics, term for term
    d = b - a
    if t >= 0.5:
        return b - d * (1 - t)
    return a + d * t


_ROUNDER = 2.0**52  # adding and removing it rounds a value in [0, 2**52) to the nearest integer, half to even


@njit(cache=True, nogil=True, inline="always")
def _round(v):  # pragma: no cover - compiled
    """numpy.rint for 0 <= v <= 255, without a library call."""
    return np.uint8((v + _ROUNDER) - _ROUNDER)


@njit(cache=True, nogil=True, inline="always")
def _pixel(v):  # pragma: no cover - compiled
    # "to uint8": round(255 * clip(v, 0, 1))
    return _round(255.0 * min(max(v, 0.0), 1.0))


@njit(cache=True, nogil=True, inline="always")
def _signal_quadrants(
    x,
    lo,
    hi,
    out,
    base,
    pitch,
    slope_table,
    network,
    pct_index,
    pct_gamma,
    alpha,
    margin,
    sorted_buf,
    up,
    dev,
    low,
    high,
):  # pragma: no cover - compiled
    """Write slope, spike and polar quadrants of one window ``x`` at ``out[base:]``; return (d_min, d_max)."""
    w = x.shape[0]
    # slope dynamics: (cx, cy, f) index a pre-rendered blob
    mean = 0.0
    for i in range(w):
        mean += x[i]
    mean /= w
    var = 0.0
    cov = 0.0
    t_mean = (w - 1) / 2.0
    t_var = 0.0
    for i in range(w):
        d = x[i] - mean
        var += d * d
        cov += (i - t_mean) * d
        t_var += (i - t_mean) * (i - t_mean)
    beta_hat = min(max((cov / t_var) / (np.sqrt(var / w) + EPS), -1.0), 1.0)
    dmean = 0.0
    for i in range(w - 1):
        dmean += x[i + 1] - x[i]
    dmean /= w - 1
    dvar = 0.0
    for i in range(w - 1):
        d = (x[i + 1] - x[i]) - dmean
        dvar += d * d
    jerk = 0.0
    peaks = 0
    for i in range(w - 2):
        jerk += abs((x[i + 2] - x[i + 1]) - (x[i + 1] - x[i]))
        peaks += (x[i] < x[i + 1]) & (x[i + 1] > x[i + 2])
    jerk /= w - 2
    jerk_hat = min(max(jerk / (np.sqrt(dvar / (w - 1)) + EPS), 0.0), 1.0)
    peak = min(peaks / w * 5, 1.0)
    f = 2 + int(np.floor(6 * peak))
    cx = int(np.floor((beta_hat + 1) / 2 * (w - 1)))
    cy = int(np.floor((1 - jerk_hat) * (w - 1)))
    blob = slope_table[f - 2, cy, cx]
    for r in range(w):
        row = out[base + r * pitch : base + r * pitch + w]
        for c in range(w):
            row[c] = blob[r, c]

    # order statistics: median, MAD and the local-range percentiles
    for i in range(w):
        sorted_buf[i] = x[i]
    _network_sort(sorted_buf, network)
    med = (sorted_buf[(w - 1) // 2] + sorted_buf[w // 2]) / 2.0
    p_low = _lerp(sorted_buf[pct_index[0]], sorted_buf[pct_index[1]], pct_gamma[0])
    p_high = _lerp(sorted_buf[pct_index[2]], sorted_buf[pct_index[3]], pct_gamma[1])
    for i in range(w):
        sorted_buf[i] = abs(x[i] - med)
    _network_sort(sorted_buf, network)
    threshold = alpha * ((sorted_buf[(w - 1) // 2] + sorted_buf[w // 2]) / 2.0 + EPS)

    # spike pattern: robust z-scores of the gated pairwise differences
    n = 0
    for i in range(w):
        for j in range(i + 1, w):
            d = x[j] - x[i]
            up[n] = d
            n += abs(d) > threshold
    m_d = 0.0
    mad_d = 1.0
    if n > 0:
        m_d = _median_of(up, n, low, high)
        for k in range(n):
            dev[k] = abs(up[k] - m_d)
        mad_d = _median_of(dev, n, low, high) + EPS
    for i in range(w):  # the gate is symmetric, so nothing passes it when no upper entry does
        row = out[base + i * pitch + w : base + i * pitch + 2 * w]
        xi = x[i]
        for j in range(w):
            d = x[j] - xi
            z = min(max((d - m_d) / mad_d, -3.0), 3.0)
            row[j] = _round(128.0 + (127.0 / 3.0) * z if abs(d) > threshold else 128.0)

    # polar distance: cos(phi_i + phi_j) = xg_i xg_j - sqrt(1 - xg_i^2) sqrt(1 - xg_j^2)
    scale = hi - lo
    for i in range(w):
        xg = min(max(((x[i] - hi) + (x[i] - lo)) / scale, -1.0), 1.0)
        sorted_buf[i] = xg
        dev[i] = np.sqrt(max(1.0 - xg * xg, 0.0))
    for i in range(w):
        row = out[base + (w + i) * pitch : base + (w + i) * pitch + w]
        xg, s = sorted_buf[i], dev[i]
        for j in range(w):
            row[j] = _pixel((xg * sorted_buf[j] - s * dev[j] + 1) / 2)
        row[i] = _pixel((xg + 1) / 2)

    # global-aware local shift descriptor
    span = p_high - p_low
    mu = (lo + hi) / 2
    d_min = min(max((p_low - margin * span - mu) / abs(mu - lo), -1.0), 1.0)
    d_max = min(max((p_high + margin * span - mu) / abs(mu - hi), -1.0), 1.0)
    return d_min, d_max


@njit(cache=True, nogil=True, inline="always")
def _cymatic_quadrant(
    q, out, corner, pitch, plane, disk, rim, radius, angle, values
):  # pragma: no cover - compiled
    """Write the cymatic pattern of descriptor ``q`` into the tile at ``out[corner:]``, all three channels.

    ``disk`` and ``rim`` are the ``(row, col)`` pixels inside and outside the unit disk; ``radius`` and
    ``angle`` are the polar coordinates of the ``disk`` pixels.
    """
    kr = 1 + 3 * ((q[0] + 1) / 2)
    kt = 1 + 3 * ((q[1] + 1) / 2)
    phr = 2 * np.pi * ((q[2] + 1) / 2)
    pht = 2 * np.pi * ((q[3] + 1) / 2)
    amp = (q[4] + 1) / 2
    mix = (q[5] + 1) / 2
    sin_phr, cos_phr = _sincos(phr)
    sin_pht, cos_pht = _sincos(pht)
    n = disk.shape[0]
    for p in range(n):  # pure arithmetic, vectorised; the sums of angles expanded
        sin_r, cos_r = _sincos(kr * radius[p])
        sin_t, cos_t = _sincos(kt * angle[p])
        c1 = (sin_r * cos_phr + cos_r * sin_phr) * (cos_t * cos_pht - sin_t * sin_pht)
        c2 = sin_r * cos_t - cos_r * sin_t
        values[p] = ((1 - mix) * c1 + mix * amp * c2 + 1) / 2
    for p in range(n):
        idx = corner + disk[p, 0] * pitch + disk[p, 1]
        pixel = _pixel(values[p])
        out[idx] = pixel
        out[idx + plane] = pixel
        out[idx + 2 * plane] = pixel
    for p in range(rim.shape[0]):
        idx = corner + rim[p, 0] * pitch + rim[p, 1]
        out[idx] = 0
        out[idx + plane] = 0
        out[idx + 2 * plane] = 0


@njit(cache=True, nogil=True)
def encode(
    hist,
    start,
    lo,
    hi,
    out,
    offsets,
    pitch,
    env_stride,
    plane,
    slope_table,
    network,
    disk,
    rim,
    radius,
    angle,
    pct_index,
    pct_gamma,
    alpha,
    margin,
    window,
    sorted_buf,
    up,
    dev,
    low,
    high,
    q,
):  # pragma: no cover - compiled
    """Encode the current window of every channel of every environment into ``out`` (flat uint8).

    Channel ``c`` (triplet ``c // 3``, slot ``c % 3``) of env ``b`` has its tile at
    ``out[b * env_stride[c] + offsets[c]:]`` with row pitch ``pitch[c]``; ``plane[c]`` is the distance between
    the tile's colour channels, used to copy the triplet's cymatic quadrant into all three.
    """
    n_env, n_chan = hist.shape[0], hist.shape[1]
    w = window.shape[0]
    for b in range(n_env):
        for t in range(n_chan // 3):
            for k in range(3):
                c = 3 * t + k
                for i in range(w):
                    window[i] = hist[b, c, start + i]
                d_min, d_max = _signal_quadrants(
                    window,
                    lo[c],
                    hi[c],
                    out,
                    b * env_stride[c] + offsets[c],
                    pitch[c],
                    slope_table,
                    network,
                    pct_index,
                    pct_gamma,
                    alpha,
                    margin,
                    sorted_buf,
                    up,
                    dev,
                    low,
                    high,
                )
                q[2 * k] = d_min
                q[2 * k + 1] = d_max
            c = 3 * t
            corner = b * env_stride[c] + offsets[c] + w * pitch[c] + w
            _cymatic_quadrant(q, out, corner, pitch[c], plane[c], disk, rim, radius, angle, dev)
