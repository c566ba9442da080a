"""What a contact model takes: PI tiles, raw windows or foot forces, and those inputs read from a dataset.

Every model class names its input in ``input_kind``; :func:`model_inputs` reads that input and the true
contact states from a :class:`~pi_gym.datasets.RolloutDataset`, at the same labelled steps for every kind.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import NDArray

from ..bounds import Bounds
from ..datasets import RolloutDataset, contact_state
from ..datasets.reader import Owned


class ModelInput(enum.Enum):
    """The input of a contact model.

    Example:
        >>> ModelInput("pi_tiles")
        <ModelInput.PI_TILES: 'pi_tiles'>
    """

    PI_TILES = "pi_tiles"
    """PI tiles of windows ``(N, n_tiles, 3, 2w, 2w)`` uint8 (:meth:`RolloutDataset.pi_windows`)."""
    RAW_WINDOWS = "raw_windows"
    """Raw windows ``(N, w, D)`` float32 (:meth:`RolloutDataset.raw_windows`)."""
    FOOT_FORCE = "foot_force"
    """Vertical foot forces ``(N, n_legs)`` at the window ends, the simulator's contact forces: an oracle
    (:func:`vertical_forces`)."""
    FOOT_FORCE_ESTIMATE = "foot_force_estimate"
    """Vertical foot forces ``(N, n_legs)`` at the window ends, estimated from the joint torques: what a robot
    without foot sensors computes (:func:`vertical_forces`)."""


FORCE_SIGNALS = {
    "foot_force": "the GRF baseline needs the foot_force signal",
    "foot_force_estimate": "the estimated-force baseline needs the foot_force_estimate signal (recorded by "
    "datasets collected after pi-gym 0.1.0)",
}
"""The force signals :func:`vertical_forces` reads, and what it says when a dataset lacks one."""


def vertical_forces(
    dataset: RolloutDataset,
    first: int | None = None,
    stride: int = 1,
    reset_steps: int = 0,
    signal: str = "foot_force",
    owned: Owned | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Vertical foot forces ``(N, n_legs)`` (``<signal>/<leg>/z``, base frame) and the contacts.

    Taken at the steps where the windows of a dataset with the same ``first``, ``stride`` and
    ``reset_steps`` end.

    Args:
        dataset: The episodes.
        first: Step of each episode at which the first window ends.
        stride: Steps between consecutive windows.
        reset_steps: Also the steps of the windows ending in the first ``reset_steps`` steps of an episode.
        signal: ``foot_force``, the simulator's contact force (an oracle: the labels come from the same
            contacts), or ``foot_force_estimate``, the force estimated from the joint torques.
        owned: Only at the steps it marks (:meth:`~pi_gym.datasets.RolloutDataset.raw_windows`).

    Raises:
        ValueError: If ``signal`` is neither, or the dataset does not read it.
    """
    if signal not in FORCE_SIGNALS:
        raise ValueError(f"signal must be one of {list(FORCE_SIGNALS)}, got {signal!r}")
    if signal not in dataset.signals:
        raise ValueError(f"{FORCE_SIGNALS[signal]}; the dataset reads {list(dataset.signals)}")
    names = dataset.layout.feature_names
    columns = [names.index(f"{signal}/{leg.name}/z") for leg in dataset.layout.morphology.legs]
    x, contact = dataset.samples(first, stride, reset_steps, owned)
    return x[:, columns], contact


def model_inputs(
    kind: ModelInput,
    dataset: RolloutDataset,
    bounds: Bounds | None,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
    owned: Owned | None = None,
) -> tuple[NDArray, NDArray[np.int64]]:
    """The inputs of a model of input ``kind`` and the true contact states, at the ends of the same windows.

    :func:`model_windows`, its per-foot contacts coded as states (:func:`~pi_gym.datasets.contact_state`).
    """
    x, contact = model_windows(kind, dataset, bounds, first, stride, reset_steps, lead, owned)
    return x, contact_state(contact)


def model_windows(
    kind: ModelInput,
    dataset: RolloutDataset,
    bounds: Bounds | None,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
    owned: Owned | None = None,
) -> tuple[NDArray, NDArray[np.bool_]]:
    """The inputs of a model of input ``kind`` and the per-foot contacts ``(N, n_legs)`` at the window ends.

    Args:
        kind: What the model takes.
        dataset: The episodes.
        bounds: The bounds that encode the PIs (PI tiles only).
        first: Step of each episode at which the first window ends (default ``w - 1``).
        stride: Steps between consecutive windows.
        reset_steps: Also the windows ending at each of the first ``reset_steps`` steps of every episode
            (padded as after a reset; see :meth:`RolloutDataset.window_ends`).
        lead: Windows end this many steps after the step whose contacts they are given (an offline labeller;
            see :meth:`RolloutDataset.raw_windows`); foot forces have no window, so none.
        owned: Only the windows of the labelled steps it marks, the others never built (a part of a split
            by window: :meth:`~pi_gym.contact.windows.WindowSplit.owns`).
    """
    if lead and kind in (ModelInput.FOOT_FORCE, ModelInput.FOOT_FORCE_ESTIMATE):
        raise ValueError(f"foot forces are read at the labelled step itself: lead must be 0, got {lead}")
    if kind is ModelInput.PI_TILES:
        if bounds is None:
            raise ValueError("a PI model needs bounds to encode its windows")
        x, contact = dataset.pi_windows(bounds, first, stride, reset_steps, lead, owned)
    elif kind is ModelInput.RAW_WINDOWS:
        x, contact = dataset.raw_windows(first, stride, reset_steps, lead, owned)
    else:
        x, contact = vertical_forces(dataset, first, stride, reset_steps, kind.value, owned)
    return x, contact
