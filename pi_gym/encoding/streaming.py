"""The streaming encoder: ring buffers of raw signals in, Proprioceptive Images out, for a batch of envs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels
from .equations import MAX_ABS, PERCENTILES, check_bounds, cymatic_grid, slope_blob

NanPolicy = Literal["raise", "hold"]


@dataclass(frozen=True, eq=False)
class SignalGroup:
    """One named signal that becomes one image: a triplet, or a grid of triplets (one per leg).

    A triplet is three scalar signals that share an image, one per colour channel: the x, y, z of a trunk
    vector (a ``(1, 1)`` grid, image ``3 x 2w x 2w``), or the HAA, HFE, KFE joints of a leg. A leg signal is a
    grid of triplets laid out like the robot, rows front to back and columns left to right: a quadruped's
    ``(2, 2)`` grid holds ``[[LF, RF], [LH, RH]]`` and gives a ``3 x 4w x 4w`` image.

    Args:
        name: Key of the group's image, e.g. ``"joint_pos"``.
        lo: Lower global bounds, broadcastable to ``(*grid, 3)``: a scalar, one per triplet channel ``(3,)``,
            or one per scalar signal.
        hi: Upper global bounds, same shape rules as ``lo``.
        grid: ``(rows, cols)`` of triplets.
        channel_names: Optional names of the ``rows * cols * 3`` scalar signals, in sample order; used in
            error messages. Defaults to ``name[row,col,k]`` (``name[k]`` for a single triplet).

    Example:
        >>> g = SignalGroup("joint_pos", lo=[-0.8, -1.0, -2.7], hi=[0.8, 3.5, -0.8], grid=(2, 2))
        >>> g.n_features, g.sample_shape
        (12, (2, 2, 3))
    """

    name: str
    lo: ArrayLike
    hi: ArrayLike
    grid: tuple[int, int] = (1, 1)
    channel_names: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a signal group needs a non-empty string name, got {self.name!r}")
        grid = tuple(self.grid)
        if len(grid) != 2 or not all(isinstance(n, int | np.integer) and n >= 1 for n in grid):
            raise ValueError(f"grid of group {self.name!r} must be two positive integers, got {self.grid!r}")
        object.__setattr__(self, "grid", (int(grid[0]), int(grid[1])))
        lo, hi = check_bounds(self.lo, self.hi)
        try:
            lo, hi = (np.broadcast_to(b, self.sample_shape).copy() for b in (lo, hi))
        except ValueError:
            raise ValueError(
                f"bounds of group {self.name!r} must broadcast to {self.sample_shape}, got shape {lo.shape}"
            ) from None
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        if self.channel_names is None:
            rows, cols = self.grid
            names = (
                tuple(f"{self.name}[{k}]" for k in range(3))
                if self.grid == (1, 1)
                else tuple(
                    f"{self.name}[{r},{c},{k}]" for r in range(rows) for c in range(cols) for k in range(3)
                )
            )
        else:
            names = tuple(self.channel_names)
            if len(names) != self.n_features:
                raise ValueError(
                    f"group {self.name!r} has {self.n_features} signals, got {len(names)} channel names"
                )
        object.__setattr__(self, "channel_names", names)

    @property
    def sample_shape(self) -> tuple[int, int, int]:
        """Shape of one environment's sample of this group: ``(rows, cols, 3)``."""
        return (*self.grid, 3)

    @property
    def n_features(self) -> int:
        """Number of scalar signals in the group."""
        return self.grid[0] * self.grid[1] * 3

    def image_shape(self, window: int) -> tuple[int, int, int]:
        """Channel-first shape of the group's image for a window length."""
        return (3, 2 * window * self.grid[0], 2 * window * self.grid[1])


class PIEncoder:
    """Streaming Proprioceptive Image encoder for a batch of environments.

    Holds one history (ring buffer) of ``window`` samples per scalar signal per environment. :meth:`reset`
    fills the histories of the environments that start an episode with their first sample; :meth:`push`
    appends one time step for every environment and returns every group's image, encoded by one compiled
    kernel call. Steady-state :meth:`push` allocates nothing but its output.

    A sample is one row per environment of all groups' signals, concatenated in group order; inside a group,
    triplets go row by row through the grid and the three channels of a triplet are adjacent (see
    :attr:`feature_names`). A mapping from group name to ``(num_envs, *sample_shape)`` arrays works too.

    Args:
        groups: The signal groups, in sample order; names must be unique.
        window: Window length ``w >= 3`` (images are ``2w`` per triplet side).
        num_envs: Number of environments ``B``.
        alpha: Spike-gate sensitivity, ``> 0``.
        margin: Widening of the local range, ``>= 0``.
        nan_policy: What a NaN, an infinity or a value beyond ``|x| <= 1e150`` in :meth:`push` does:
            ``"raise"`` (default) raises ``ValueError`` naming the group and channel; ``"hold"`` reuses that
            channel's last valid value. A :meth:`reset` sample has no history to hold and always raises.

    Example:
        >>> enc = PIEncoder([SignalGroup("base_ang_vel", lo=-5.0, hi=5.0)], window=10, num_envs=2)
        >>> images = enc.reset(np.zeros((2, 3)))
        >>> images = enc.push(np.full((2, 3), 0.5))
        >>> images["base_ang_vel"].shape, images["base_ang_vel"].dtype
        ((2, 3, 20, 20), dtype('uint8'))
    """

    def __init__(
        self,
        groups: Sequence[SignalGroup],
        window: int = 10,
        num_envs: int = 1,
        *,
        alpha: float = 1.0,
        margin: float = 0.05,
        nan_policy: NanPolicy = "raise",
    ) -> None:
        groups = tuple(groups)
        if not groups or not all(isinstance(g, SignalGroup) for g in groups):
            raise ValueError(f"expected a non-empty sequence of SignalGroup, got {groups!r}")
        names = [g.name for g in groups]
        if len(set(names)) != len(names):
            raise ValueError(f"signal group names must be unique, got {names}")
        if not isinstance(window, int | np.integer) or window < 3:
            raise ValueError(f"window must be an integer >= 3 (jerk needs two differences), got {window!r}")
        if not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha must be a finite number > 0, got {alpha!r}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
        if nan_policy not in ("raise", "hold"):
            raise ValueError(f"nan_policy must be 'raise' or 'hold', got {nan_policy!r}")
        self.groups = groups
        self.window = w = int(window)
        self.num_envs = n_env = int(num_envs)
        self.alpha = float(alpha)
        self.margin = float(margin)
        self.nan_policy: NanPolicy = nan_policy
        self.feature_names: tuple[str, ...] = tuple(n for g in groups for n in g.channel_names)
        self.image_shapes: dict[str, tuple[int, int, int]] = {g.name: g.image_shape(w) for g in groups}
        self.n_features = n_chan = len(self.feature_names)
        self._feature_group = [g.name for g in groups for _ in range(g.n_features)]

        # Output layout: one flat buffer, group after group, each (B, 3, H, W); per channel its tile offset.
        offsets, pitch, env_stride, plane = [], [], [], []
        self._slices: list[tuple[str, int, int, tuple[int, ...]]] = []
        base = 0
        for g in groups:
            _, height, width = shape = self.image_shapes[g.name]
            for r in range(g.grid[0]):
                for col in range(g.grid[1]):
                    for k in range(3):
                        offsets.append(base + k * height * width + 2 * w * (r * width + col))
                        pitch.append(width)
                        env_stride.append(3 * height * width)
                        plane.append(height * width)
            size = n_env * 3 * height * width
            self._slices.append((g.name, base, base + size, (n_env, *shape)))
            base += size
        self._out_size = base
        self._layout = tuple(np.asarray(a, dtype=np.int64) for a in (offsets, pitch, env_stride, plane))
        self._lo = np.concatenate([g.lo.ravel() for g in groups])
        self._hi = np.concatenate([g.hi.ravel() for g in groups])

        # Constants of the equations: the blob image of every (f, cy, cx), a sorting network for a window,
        # the polar grid of the cymatic pattern, and where numpy's linear percentiles interpolate.
        f, cy, cx = np.meshgrid(np.arange(2, 9), np.arange(w), np.arange(w), indexing="ij")
        radius, angle, inside = cymatic_grid(w)
        virtual = (w - 1) * (np.asarray(PERCENTILES) / 100)
        below = np.floor(virtual)
        self._tables = (
            np.ascontiguousarray(slope_blob(cx, cy, f, w)),
            _kernels.sorting_network(w),
            np.argwhere(inside),
            np.argwhere(~inside),
            radius[inside],
            angle[inside],
            np.stack([below, np.minimum(below + 1, w - 1)], axis=-1).ravel().astype(np.int64),
            virtual - below,
        )

        # State and work buffers, allocated once.
        self._hist = np.zeros((n_env, n_chan, 2 * w))
        self._start = 0
        self._ready = np.zeros(n_env, dtype=bool)
        self._all_ready = False
        self._mode = np.zeros(n_env, dtype=np.int8)
        self._staging = np.empty((n_env, n_chan))
        n_pairs = w * (w - 1) // 2
        self._scratch = (
            np.empty(w),
            np.empty(w),
            np.empty(n_pairs),
            np.empty(max(n_pairs, w * w)),
            np.empty(n_pairs),
            np.empty(n_pairs),
            np.empty(6),
        )  # window, sorted window, gated differences, deviations / cymatic values, selection x2, q

    @property
    def bounds(self) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Global bounds ``(lo, hi)`` of every group, each of shape ``(rows, cols, 3)``."""
        return {g.name: (g.lo.copy(), g.hi.copy()) for g in self.groups}

    def windows(self) -> NDArray[np.float64]:
        """Every environment's current window of samples, ``(num_envs, window, n_features)``, oldest first.

        The samples as the images see them (after a reset, every slot holds the first sample; under
        ``nan_policy="hold"``, held values), in sample order (:attr:`feature_names`); a copy.

        Example:
            >>> enc = PIEncoder([SignalGroup("base_ang_vel", lo=-5.0, hi=5.0)], window=3)
            >>> _ = enc.reset(np.zeros((1, 3)))
            >>> _ = enc.push(np.ones((1, 3)))
            >>> enc.windows()[0, :, 0].tolist()
            [0.0, 0.0, 1.0]
        """
        return self._hist[:, :, self._start : self._start + self.window].transpose(0, 2, 1).copy()

    def reset(
        self, sample: ArrayLike | Mapping[str, ArrayLike], mask: ArrayLike | None = None
    ) -> dict[str, NDArray[np.uint8]]:
        """Start the histories of the masked environments: every slot of their window is ``sample``.

        Args:
            sample: ``(num_envs, n_features)`` array (or mapping of group arrays); rows outside ``mask`` are
                ignored.
            mask: Boolean ``(num_envs,)``; ``None`` resets every environment.

        Returns:
            Every group's images, ``(num_envs, 3, H, W)`` uint8, of all environments' current windows.

        Raises:
            ValueError: On a wrong shape, or a NaN, infinite or out-of-range value in a reset row.
        """
        self._mode[:] = 2 if mask is None else np.where(self._check_mask(mask), 2, 0)
        self._store(sample)
        self._ready |= self._mode == 2
        self._all_ready = bool(self._ready.all())
        return self._encode()

    def push(
        self, sample: ArrayLike | Mapping[str, ArrayLike], reset_mask: ArrayLike | None = None
    ) -> dict[str, NDArray[np.uint8]]:
        """Append one time step for every environment and return every group's images.

        Args:
            sample: ``(num_envs, n_features)`` array of the newest values (or mapping of group arrays).
            reset_mask: Optional boolean ``(num_envs,)``: those environments start a new history with this
                sample (as :meth:`reset`), the others append it. This is how vector environments autoreset.

        Returns:
            Every group's images, ``(num_envs, 3, H, W)`` uint8.

        Raises:
            RuntimeError: If an environment that appends was never reset.
            ValueError: On a wrong shape, or an invalid value under ``nan_policy="raise"``.
        """
        self._mode[:] = 1 if reset_mask is None else np.where(self._check_mask(reset_mask), 2, 1)
        if not self._all_ready:
            waiting = np.flatnonzero(~self._ready & (self._mode == 1))
            if waiting.size:
                raise RuntimeError(
                    f"call reset() before push(): environments {waiting.tolist()} have no history"
                )
        self._store(sample)
        self._start = (self._start + 1) % self.window
        self._ready[:] = self._all_ready = True
        return self._encode()

    def _check_mask(self, mask: ArrayLike) -> NDArray[np.bool_]:
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(
                f"expected a boolean mask of shape ({self.num_envs},), got {mask.dtype} {mask.shape}"
            )
        return mask

    def _as_rows(self, sample: ArrayLike | Mapping[str, ArrayLike]) -> NDArray[np.float64]:
        expected = (self.num_envs, self.n_features)
        if isinstance(sample, Mapping):
            if set(sample) != set(self.image_shapes):
                raise ValueError(
                    f"expected a sample for groups {sorted(self.image_shapes)}, got {sorted(sample)}"
                )
            col = 0
            for g in self.groups:
                value = np.asarray(sample[g.name])
                if value.shape not in ((self.num_envs, *g.sample_shape), (self.num_envs, g.n_features)):
                    shape = (self.num_envs, *g.sample_shape)
                    raise ValueError(
                        f"expected the sample of group {g.name!r} to have shape {shape}, got {value.shape}"
                    )
                self._staging[:, col : col + g.n_features] = value.reshape(self.num_envs, g.n_features)
                col += g.n_features
            return self._staging
        rows = np.asarray(sample)
        if rows.shape != expected:
            raise ValueError(
                f"expected a sample of shape {expected} (num_envs, n_features), got {rows.shape}"
            )
        if not np.issubdtype(rows.dtype, np.number) or np.iscomplexobj(rows):
            raise ValueError(f"expected a real-valued sample, got dtype {rows.dtype}")
        return np.ascontiguousarray(rows, dtype=np.float64)

    def _store(self, sample: ArrayLike | Mapping[str, ArrayLike]) -> None:
        rows = self._as_rows(sample)
        bad = _kernels.store(self._hist, self._start, rows, self._mode, self.nan_policy == "hold")
        if bad >= 0:
            env, chan = divmod(int(bad), self.n_features)
            hint = " (a reset has no history to hold)" if self.nan_policy == "hold" else ""
            raise ValueError(
                f"invalid value {float(rows[env, chan])!r} in group {self._feature_group[chan]!r}, channel "
                f"{self.feature_names[chan]!r}, environment {env}: expected a finite value with "
                f"|x| <= {MAX_ABS:g} (nan_policy={self.nan_policy!r}){hint}"
            )

    def _encode(self) -> dict[str, NDArray[np.uint8]]:
        out = np.empty(self._out_size, dtype=np.uint8)
        _kernels.encode(
            self._hist, self._start, self._lo, self._hi, out, *self._layout, *self._tables, self.alpha,
            self.margin, *self._scratch,
        )  # fmt: skip
        return {name: out[a:b].reshape(shape) for name, a, b, shape in self._slices}
