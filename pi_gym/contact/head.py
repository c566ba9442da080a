"""Saved contact models and the pretrained contact heads bundled with pi-gym.

A saved model is a directory with ``model.safetensors`` (the weights; safetensors holds only tensors, so
nothing is ever unpickled) and ``card.json``: the model kind and its constructor arguments, the robots,
signals, window, legs, the bounds the PIs were encoded with, the encoding version, the dataset command and
the test metrics. ``pi_gym/contact/pretrained/<name>/`` holds the bundled heads (``docs/contact.md``).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from ..adapters import robot_name
from ..bounds import Bounds
from ..encoding import ENCODING_VERSION
from ..morphology import Morphology
from ..signals import Layout
from .data import pi_tiles
from .models import build_model, contact_probabilities

WEIGHTS, CARD = "model.safetensors", "card.json"
CARD_KEYS = ("name", "model", "robots", "signals", "window", "legs", "grid", "encoding_version", "bounds")


def pretrained_names() -> list[str]:
    """Names of the contact heads bundled with pi-gym."""
    root = resources.files("pi_gym") / "contact" / "pretrained"
    return sorted(p.name for p in root.iterdir() if p.is_dir() and (p / CARD).is_file())


def _resolve(name_or_dir: str | Path) -> Path:
    path = Path(name_or_dir)
    if path.is_dir():
        return path
    if str(name_or_dir) in pretrained_names():
        return Path(str(resources.files("pi_gym") / "contact" / "pretrained" / str(name_or_dir)))
    raise ValueError(
        f"{str(name_or_dir)!r} is neither a saved model directory nor a bundled head; bundled heads: "
        f"{pretrained_names()}"
    )


def save_model(model: nn.Module, card: dict[str, Any], out: str | Path) -> None:
    """Write ``model``'s weights (safetensors) and its ``card`` (JSON) into the directory ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(out / WEIGHTS), metadata={"format": "pi-gym contact model"})
    (out / CARD).write_text(json.dumps(card, indent=1))


def load_model(name_or_dir: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """A saved model (a directory, or the name of a bundled head) in evaluation mode, and its card.

    Raises:
        ValueError: If the card is missing, not JSON, lacks a field or has another encoding version, or the
            weights are missing, corrupt, truncated or do not fit the model the card describes.
    """
    path = _resolve(name_or_dir)
    try:
        card = json.loads((path / CARD).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path / CARD} is not a readable model card: {err}") from None
    missing = [k for k in CARD_KEYS if k not in card]
    if missing:
        raise ValueError(f"{path / CARD} lacks the fields {missing}")
    if card["encoding_version"] != ENCODING_VERSION:
        raise ValueError(
            f"{path} was trained on PIs of encoding version {card['encoding_version']}; this pi-gym encodes "
            f"version {ENCODING_VERSION}, so its images would mean something else"
        )
    try:
        state = load_file(str(path / WEIGHTS))
    except (OSError, SafetensorError) as err:
        raise ValueError(
            f"{path / WEIGHTS} is not a readable safetensors file (corrupt or truncated?): {err}"
        ) from None
    model = build_model(card["model"]["kind"], card["model"]["config"])
    try:
        model.load_state_dict(state)
    except RuntimeError as err:
        raise ValueError(f"{path / WEIGHTS} does not fit the model its card describes: {err}") from None
    return model.eval(), card


class ContactHead:
    """A trained ConcatCNN that turns PIs into per-foot contact probabilities.

    Args:
        model: A :class:`~pi_gym.contact.models.ConcatCNN`.
        card: Its card (see :mod:`pi_gym.contact.head`).

    Example:
        >>> import pi_gym
        >>> head = ContactHead.from_pretrained("b2")
        >>> env = pi_gym.make("pi_gym/B2-v0", bounds=head.bounds("b2"))
        >>> head.predict(env.reset(seed=0)[0]).shape
        (1, 4)
    """

    def __init__(self, model: nn.Module, card: dict[str, Any]) -> None:
        if card["model"]["kind"] != "concat_cnn":
            raise ValueError(
                f"a contact head takes PIs: expected a concat_cnn model, got {card['model']['kind']!r}"
            )
        self.model, self.card = model.eval(), card
        self.window, self.signals = int(card["window"]), tuple(card["signals"])
        self.morphology = Morphology.from_dict(card)
        self.layout = Layout(self.signals, self.morphology)

    @classmethod
    def from_pretrained(cls, name_or_dir: str | Path) -> ContactHead:
        """Load a bundled head by name (see :func:`pretrained_names`) or a directory written by training."""
        return cls(*load_model(name_or_dir))

    @property
    def legs(self) -> tuple[str, ...]:
        """Leg names, in the order of :meth:`predict`'s columns."""
        return tuple(leg.name for leg in self.morphology.legs)

    def bounds(self, robot: str) -> Bounds:
        """The bounds this head's PIs of ``robot`` were encoded with."""
        if robot not in self.card["bounds"]:
            raise ValueError(
                f"contact head {self.card['name']!r} was trained on robots {list(self.card['bounds'])}, not "
                f"{robot!r}; train one on {robot} with `pi-gym train-contact`"
            )
        return Bounds.from_dict(self.card["bounds"][robot])

    def bounds_for(self, env: gym.Env) -> Bounds:
        """The bounds this head's PIs of the robot of ``env`` were encoded with.

        Raises:
            ValueError: If pi-gym cannot tell the robot of ``env``; the message says how to give the bounds.
        """
        robot = robot_name(env)
        if robot is None:
            raise ValueError(
                f"cannot tell which robot {env.unwrapped.__class__.__name__} is, so not which of the contact "
                f"head's bounds (robots {list(self.card['bounds'])}) to use: pass bounds=head.bounds(robot)"
            )
        return self.bounds(robot)

    def check(self, layout: Layout, bounds: Bounds, window: int) -> None:
        """Refuse PIs this head was not trained on: other signals, legs, window or bounds.

        Raises:
            ValueError: Naming what differs, the head's value and the value given.
        """
        if tuple(layout.signals) != self.signals:
            raise ValueError(f"contact head expects signals {list(self.signals)}, got {list(layout.signals)}")
        if layout.morphology.placement != self.morphology.placement:
            raise ValueError(
                f"contact head expects (grid, legs (name, cell)) {self.morphology.placement}, got "
                f"{layout.morphology.placement}"
            )
        if window != self.window:
            raise ValueError(f"contact head expects window {self.window}, got {window}")
        robot = bounds.meta.get("robot")
        known = {r: Bounds.from_dict(b) for r, b in self.card["bounds"].items()}
        if not any(bounds == b for b in known.values()):
            raise ValueError(
                f"the bounds in use (robot {robot!r}) are not those the contact head {self.card['name']!r} "
                f"was trained with (robots {list(known)}): pass bounds=head.bounds(robot) to the wrapper"
            )

    @torch.inference_mode()
    def predict(self, observation: dict[str, NDArray[np.uint8]]) -> NDArray[np.float32]:
        """Per-foot contact probabilities ``(B, n_legs)`` of a PI observation, single or batched.

        Args:
            observation: The PI images by signal, each ``(3, H, W)`` or ``(B, 3, H, W)`` (other keys ignored).
        """
        tiles = pi_tiles({s: observation[s] for s in self.signals}, self.layout)
        x = torch.from_numpy(np.ascontiguousarray(tiles))
        logits = self.model(x if x.ndim == 5 else x[None])
        return contact_probabilities(logits, len(self.legs)).numpy().astype(np.float32)


def load_contact_head(contact_head: str | Path | ContactHead) -> ContactHead:
    """A contact head from its bundled name or directory, or the head itself.

    The wrappers import this module only when a head is asked for, so they run without torch.
    """
    return (
        contact_head if isinstance(contact_head, ContactHead) else ContactHead.from_pretrained(contact_head)
    )
