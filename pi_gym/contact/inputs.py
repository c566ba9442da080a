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
    """Vertical foot forces ``(N, n_legs)`` at the window ends (:func:`vertical_forces`)."""


def vertical_forces(
    dataset: RolloutDataset, first: int | None = None, stride: int = 1, reset_steps: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Vertical foot forces ``(N, n_legs)`` (``foot_force/<leg>/z``, base frame) and the contacts.

    Taken at the steps where the windows of a dataset with the same ``first``, ``stride`` and
    ``reset_steps`` end.
    """
    if "foot_force" not in dataset.signals:
        raise ValueError(f"the GRF baseline needs the foot_force signal; the dataset reads {dataset.signals}")
    names = dataset.layout.feature_names
    columns = [names.index(f"foot_force/{leg.name}/z") for leg in dataset.layout.morphology.legs]
    x, contact = dataset.samples(first, stride, reset_steps)
    return x[:, columns], contact


def model_inputs(
    kind: ModelInput,
    dataset: RolloutDataset,
    bounds: Bounds | None,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
) -> tuple[NDArray, NDArray[np.int64]]:
    """The inputs of a model of input ``kind`` and the true contact states, at the ends of the same windows.

    :func:`model_windows`, its per-foot contacts coded as states (:func:`~pi_gym.datasets.contact_state`).
    """
    x, contact = model_windows(kind, dataset, bounds, first, stride, reset_steps, lead)
    return x, contact_state(contact)


def model_windows(
    kind: ModelInput,
    dataset: RolloutDataset,
    bounds: Bounds | None,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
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
    """
    if lead and kind is ModelInput.FOOT_FORCE:
        raise ValueError(f"foot forces are read at the labelled step itself: lead must be 0, got {lead}")
    if kind is ModelInput.PI_TILES:
        if bounds is None:
            raise ValueError("a PI model needs bounds to encode its windows")
        x, contact = dataset.pi_windows(bounds, first, stride, reset_steps, lead)
    elif kind is ModelInput.RAW_WINDOWS:
        x, contact = dataset.raw_windows(first, stride, reset_steps, lead)
    else:
        x, contact = vertical_forces(dataset, first, stride, reset_steps)
    return x, contact
