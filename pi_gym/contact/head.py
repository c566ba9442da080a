"""Saved contact models and the pretrained contact heads bundled with pi-gym.

A saved model is a directory with ``model.safetensors`` (the weights; safetensors holds only tensors, so
nothing is ever unpickled) and ``card.json``, its :class:`~pi_gym.contact.card.ModelCard`: the model kind
and its constructor arguments, the robots, signals, window and legs, the PI bounds or per-robot
normalization, the encoding version, the sample rate, the data, the training and its metrics.
``pi_gym/contact/pretrained/<name>/`` holds the bundled heads (``docs/contact.md``).
"""

from __future__ import annotations

import copy
import importlib.util
import math
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from ..adapters import robot_name
from ..bounds import Bounds
from ..datasets.tiles import pi_tiles, tile_names
from ..encoding import ENCODING_VERSION
from ..extras import require
from ..morphology import Morphology
from ..signals import Layout
from ..sources import WINDOW_KEY
from .card import ModelCard
from .inputs import ModelInput, model_windows
from .models import batched_logits, build_model, contact_probabilities

if TYPE_CHECKING:
    from ..datasets import RolloutDataset

WEIGHTS, CARD = "model.safetensors", "card.json"

Backend = Literal["auto", "torch", "onnxruntime"]
"""How a head runs: ``torch`` (eager), ``onnxruntime`` (its ONNX graph) or ``auto`` (onnxruntime when
installed, the faster by ``benchmarks/contact_head.py``, else torch)."""


def resolve_backend(backend: Backend) -> Literal["torch", "onnxruntime"]:
    """The backend ``backend`` names; ``auto`` is onnxruntime when onnx and onnxruntime are installed.

    Raises:
        MissingExtraError: For ``onnxruntime`` without the ``onnx`` extra.
        ValueError: For a backend that is none of them.

    Example:
        >>> resolve_backend("torch")
        'torch'
    """
    has_ort = all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))
    if backend == "auto":
        return "onnxruntime" if has_ort else "torch"
    if backend == "onnxruntime" and not has_ort:
        for module in ("onnx", "onnxruntime"):
            require(module, "onnx", "the contact heads' onnxruntime backend")
    if backend not in ("torch", "onnxruntime"):
        raise ValueError(f"backend must be 'auto', 'torch' or 'onnxruntime', got {backend!r}")
    return backend


def _pretrained_root() -> Path:
    """The folder of the bundled heads."""
    return Path(str(resources.files("pi_gym") / "contact" / "pretrained"))


def pretrained_names() -> list[str]:
    """Names of the contact heads bundled with pi-gym.

    Example:
        >>> "b2" in pretrained_names()
        True
    """
    return sorted(p.name for p in _pretrained_root().iterdir() if p.is_dir() and (p / CARD).is_file())


def _walking_agreement(metrics: dict[str, Any]) -> float | None:
    """The lowest per-foot agreement over all steps of MPC walking in a card's agreement metrics."""
    tables = [
        v
        for k, v in metrics.get("agreement", {}).items()
        if k.startswith("per_foot_agreement") and not k.endswith("_no_noise")
    ]
    values = [t["mpc / walk"]["all steps"] for t in tables if "mpc / walk" in t]
    return min(values) if values else None


def bundled_heads() -> list[dict[str, Any]]:
    """One summary per bundled head: its name, model kind, robots, window and headline numbers.

    ``state_accuracy`` is the card's test split's, at every step (every bundled card's), and
    ``walking_agreement`` the lowest over the head's robots of the per-foot agreement with the simulator over
    every step of fresh MPC walking episodes (``None`` where the card has none).

    Example:
        >>> [h["name"] for h in bundled_heads()][:2]
        ['b2', 'b2-concat']
    """
    rows = []
    for name in pretrained_names():
        card = ModelCard.from_json(model_dir(name) / CARD)
        rows.append({
            "name": name, "kind": card.model.kind, "robots": list(card.robots), "window": card.window,
            "state_accuracy": card.metrics.get("test", {}).get("state_accuracy"),
            "walking_agreement": _walking_agreement(card.metrics),
        })  # fmt: skip
    return rows


def model_dir(name_or_dir: str | Path) -> Path:
    """The directory of a saved model: the bundled head of that name, or ``name_or_dir`` itself.

    A directory that holds a card is that model; else a bundled head's name is that head, even where the
    working directory holds a folder of the name without a card (a dataset ``b2/``, say).

    Raises:
        ValueError: If it is neither, naming the bundled heads.

    Example:
        >>> model_dir("b2").name
        'b2'
    """
    path = Path(name_or_dir)
    if (path / CARD).is_file():
        return path
    if str(name_or_dir) in pretrained_names():
        return _pretrained_root() / str(name_or_dir)
    if path.is_dir():
        return path  # its missing card is named by whoever reads it
    raise ValueError(
        f"{str(name_or_dir)!r} is neither a saved model directory nor a bundled head; bundled heads: "
        f"{pretrained_names()}"
    )


def save_model(model: nn.Module, card: ModelCard, out: str | Path) -> None:
    """Write ``model``'s weights (safetensors) and its ``card`` (JSON) into the directory ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(out / WEIGHTS), metadata={"format": "pi-gym contact model"})
    card.to_json(out / CARD)


def load_model(name_or_dir: str | Path) -> tuple[nn.Module, ModelCard]:
    """A saved model (a directory, or the name of a bundled head) in evaluation mode, and its card.

    Raises:
        ValueError: If the card is missing, not JSON, not a card (:meth:`ModelCard.from_dict`) or of another
            encoding version, or the weights are missing, corrupt, truncated or do not fit the model the
            card describes.

    Example:
        >>> model, card = load_model("b2-mlp")
        >>> card.model.kind, model.input_kind.name
        ('mlp', 'RAW_WINDOWS')
    """
    path = model_dir(name_or_dir)
    card = ModelCard.from_json(path / CARD)
    if card.encoding_version != ENCODING_VERSION:
        raise ValueError(
            f"{path} was trained on PIs of encoding version {card.encoding_version}; this pi-gym encodes "
            f"version {ENCODING_VERSION}, so its images would mean something else"
        )
    try:
        state = load_file(str(path / WEIGHTS))
    except (OSError, SafetensorError) as err:
        raise ValueError(
            f"{path / WEIGHTS} is not a readable safetensors file (corrupt or truncated?): {err}"
        ) from None
    try:
        model = build_model(card.model.kind, card.model.config)
    except (TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{path / CARD}: its model {card.model.kind!r} cannot be built: {err}") from None
    try:
        model.load_state_dict(state)
    except RuntimeError as err:
        raise ValueError(f"{path / WEIGHTS} does not fit the model its card describes: {err}") from None
    return model.eval(), card


def set_normalization(model: nn.Module, scale: dict[str, list[float]]) -> None:
    """Set a raw-window model's feature ``mean`` and ``std`` buffers (a per-robot card's, for one robot).

    Raises:
        ValueError: If ``scale`` has another number of features than the model.
    """
    for key in ("mean", "std"):
        buffer = getattr(model, key)
        values = torch.as_tensor(scale[key], dtype=buffer.dtype)
        if values.shape != buffer.shape:
            raise ValueError(
                f"the normalization's {key} has {values.numel()} features, the model takes {buffer.numel()}"
            )
        buffer.copy_(values)


class ContactHead:
    """A trained contact model that turns PI observations into per-foot contact probabilities.

    A head of PI tiles (ConcatCNN, LightCNN) reads the PI images of the observation; a head of raw windows
    (WindowMLP) reads the last ``w`` samples themselves, under :data:`~pi_gym.sources.WINDOW_KEY`, which the
    PI wrappers give it from their histories. :attr:`inputs` names what a head reads.

    Args:
        model: A model of PI tiles (:class:`~pi_gym.contact.models.ConcatCNN`, ``LightCNN``) or of raw
            windows (:class:`~pi_gym.contact.models.WindowMLP`).
        card: Its card.
        backend: How :meth:`predict` runs (see :data:`Backend`); onnxruntime runs the graph of
            :meth:`export_onnx` with ``torch.get_num_threads()`` threads and matches torch within 1e-4.
        robot: The robot the head reads, one of the card's. Needed by a head of raw windows normalized
            per robot (a card with ``normalization``, ``pi-gym train-contact --normalize per_robot``),
            which reads each robot by its own statistics, and by a head of robots sampled at different
            rates (a ``control_dt`` by robot), which takes that robot's; :meth:`check_env` then refuses
            another robot's env (a raw-window head) and another rate.

    Example:
        >>> import pi_gym
        >>> head = ContactHead.from_pretrained("b2")
        >>> env = pi_gym.make("pi_gym/B2-v0", bounds=head.bounds("b2"))
        >>> head.predict(env.reset(seed=0)[0]).shape
        (1, 4)
    """

    def __init__(
        self, model: nn.Module, card: ModelCard, backend: Backend = "auto", robot: str | None = None
    ) -> None:
        kind = getattr(model, "input_kind", None)
        if kind not in (ModelInput.PI_TILES, ModelInput.RAW_WINDOWS):
            raise ValueError(
                "a contact head takes PIs or raw windows: expected a model of PI tiles or raw windows, got "
                f"{card.model.kind!r}"
            )
        lead = card.training.config.adaptation.lead
        if lead:
            raise ValueError(
                f"contact model {card.name!r} labels each step from windows that end {lead} steps later "
                "(its card's training.lead): an offline labeller, e.g. a teacher for train-contact's "
                "--unlabelled data; an env has no later samples, so it is no head"
            )
        if robot is not None:
            card.check_robot(robot)
        if card.normalization:
            if robot is None:
                raise ValueError(
                    f"contact head {card.name!r} normalizes each robot's windows by that robot's own "
                    f"statistics: say which robot it reads, robot= one of {list(card.robots)} (a wrapper "
                    "given the head's name makes it for its env's robot)"
                )
            model = copy.deepcopy(model)  # the caller's model stays as it was
            set_normalization(model, card.normalization[robot])
        self.robot = robot
        """The robot this head was made for, if one was given."""
        self.model, self.input_kind = model.eval(), kind
        self.card = card
        """The head's :class:`~pi_gym.contact.card.ModelCard`."""
        self.window, self.signals = card.window, card.signals
        self.morphology: Morphology = card.morphology
        self.layout = Layout(self.signals, self.morphology)
        self.inputs: tuple[str, ...] = self.signals if self.uses_pis else (WINDOW_KEY,)
        """The observation keys :meth:`predict` reads: the PI images by signal, or the raw window."""
        if self.uses_pis:
            tiles, takes = len(tile_names(self.layout)), model.config.get("n_images")
        else:
            tiles, takes = self.layout.size, model.config.get("n_features")
        if takes != tiles:
            what = "PI tiles" if self.uses_pis else "features per step"
            raise ValueError(
                f"contact head {card.name!r}: its model takes {takes} {what}, but its signals "
                f"{list(self.signals)} on legs {self.legs} give {tiles}; the card does not describe the model"
            )
        self.control_dt = card.control_dt_for(robot)
        """Seconds per step of the PIs this head was trained on (:attr:`ModelCard.control_dt`); its
        :attr:`robot`'s, for a head of robots sampled at different rates."""
        self.temperature = float(card.temperature)
        """The logits are divided by it before the softmax (1 unless the card was calibrated)."""
        self.backend = resolve_backend(backend)
        self._session: Any = None

    def __getstate__(self) -> dict[str, Any]:
        """The head without its onnxruntime session (which cannot be copied; the copy builds its own)."""
        return {**self.__dict__, "_session": None}

    @classmethod
    def from_pretrained(
        cls, name_or_dir: str | Path, backend: Backend = "auto", robot: str | None = None
    ) -> ContactHead:
        """Load a bundled head by name (see :func:`pretrained_names`) or a directory written by training.

        ``robot`` as the constructor's (needed by a head normalized per robot).

        Example:
            >>> head = ContactHead.from_pretrained("quadrupeds-mlp", robot="go1")
            >>> head.robot, head.legs, head.uses_pis
            ('go1', ('LF', 'RF', 'LH', 'RH'), False)
        """
        return cls(*load_model(name_or_dir), backend=backend, robot=robot)

    @property
    def uses_pis(self) -> bool:
        """Whether the head reads PI images (else the raw window, :data:`~pi_gym.sources.WINDOW_KEY`)."""
        return self.input_kind is ModelInput.PI_TILES

    @property
    def legs(self) -> tuple[str, ...]:
        """Leg names, in the order of :meth:`predict`'s columns."""
        return tuple(leg.name for leg in self.morphology.legs)

    def bounds(self, robot: str) -> Bounds:
        """The bounds this head's PIs of ``robot`` were encoded with (a head of PI tiles only).

        Raises:
            ValueError: For a head of raw windows, or a robot the head was not trained on.

        Example:
            >>> ContactHead.from_pretrained("b2").bounds("b2").sources["joint_pos"]  # doctest: +ELLIPSIS
            '...'
        """
        if not self.uses_pis:
            raise ValueError(
                f"contact head {self.card.name!r} reads raw windows, not PIs: it has no PI bounds, and "
                "the PIs beside it may use any"
            )
        bounds = self.card.bounds or {}
        if robot not in bounds:
            raise ValueError(
                f"contact head {self.card.name!r} was trained on robots {list(bounds)}, not "
                f"{robot!r}; train one on {robot} with `pi-gym train-contact`"
            )
        return bounds[robot]

    def bounds_for(self, env: gym.Env) -> Bounds | None:
        """The bounds this head's PIs of the robot of ``env`` were encoded with; None for a raw-window head.

        Raises:
            ValueError: If pi-gym cannot tell the robot of ``env``; the message says how to give the bounds.

        Example:
            >>> import pi_gym
            >>> head = ContactHead.from_pretrained("b2")
            >>> head.bounds_for(pi_gym.envs.LocomotionEnv("b2")) == head.bounds("b2")
            True
        """
        if not self.uses_pis:
            return None
        robot = robot_name(env)
        if robot is None:
            raise ValueError(
                f"cannot tell which robot {env.unwrapped.__class__.__name__} is, so not which of the contact "
                f"head's bounds (robots {list(self.card.robots)}) to use: pass bounds=head.bounds(robot)"
            )
        return self.bounds(robot)

    def check_env(self, env: gym.Env) -> None:
        """Refuse an env this head was not trained on: another sample rate, or another robot.

        The rate is ``env.unwrapped.dt`` (envs that report none pass). The robot is checked here for a head
        of raw windows or one made for a robot (:attr:`robot`), where pi-gym can tell it
        (:func:`~pi_gym.adapters.robot_name`); another PI head checks its robots through their bounds
        (:meth:`bounds_for`, :meth:`check`).

        Raises:
            ValueError: Naming both rates, if ``env.unwrapped.dt`` differs from :attr:`control_dt`; naming
                the robots, if a raw-window head gets another robot than its card's, or than the
                :attr:`robot` it was made for.

        Example:
            >>> from pi_gym.envs import LocomotionEnv
            >>> ContactHead.from_pretrained("b2-mlp").check_env(LocomotionEnv("go1"))  # doctest: +ELLIPSIS
            Traceback (most recent call last):
            ValueError: contact head 'b2-mlp' was trained on robots ['b2'], not 'go1'; ...
        """
        robot = None if self.uses_pis and self.robot is None else robot_name(env)
        if robot is not None:
            self.card.check_robot(robot)
        if robot is not None and self.robot is not None and robot != self.robot:
            raise ValueError(
                f"contact head {self.card.name!r} was made for {self.robot!r} (that robot's statistics "
                f"and sample rate); this env is {robot!r}: make it with robot={robot!r}"
            )
        dt = getattr(env.unwrapped, "dt", None)
        if dt is not None and not math.isclose(float(dt), self.control_dt, rel_tol=1e-6):
            raise ValueError(
                f"contact head {self.card.name!r} was trained on PIs sampled every {self.control_dt} s "
                f"({1 / self.control_dt:g} Hz); this env steps every {dt} s, so its images span another "
                f"time: make the env with control_dt={self.control_dt}, or train a head at its rate"
            )

    def check(self, layout: Layout, bounds: Bounds, window: int) -> None:
        """Refuse PIs this head was not trained on: other signals, legs, window or bounds (PI heads).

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
        if not self.uses_pis:
            return
        robot = bounds.meta.get("robot")
        known = self.card.bounds or {}
        if not any(bounds == b for b in known.values()):
            raise ValueError(
                f"the bounds in use (robot {robot!r}) are not those the contact head {self.card.name!r} "
                f"was trained with (robots {list(known)}): pass bounds=head.bounds(robot) to the wrapper"
            )

    def _inputs(self, observation: dict[str, NDArray]) -> dict[str, NDArray]:
        """The inputs of ``observation`` this head reads, batched; a clear error for missing ones."""
        missing = [k for k in self.inputs if k not in observation]
        if missing:
            what = "the PI images" if self.uses_pis else "the raw window"
            raise ValueError(
                f"contact head {self.card.name!r} reads {what} {list(self.inputs)}; the observation "
                f"lacks {missing} (it has {sorted(observation)})"
            )
        if self.uses_pis:
            images = {s: np.asarray(observation[s]) for s in self.signals}
            images = {s: np.ascontiguousarray(v if v.ndim == 4 else v[None]) for s, v in images.items()}
            for s, image in images.items():
                if image.dtype != np.uint8 or image.shape[1:] != self._image_shape(s):
                    raise ValueError(
                        f"contact head {self.card.name!r} reads {s!r} as uint8 PIs (B, "
                        f"{', '.join(map(str, self._image_shape(s)))}), got {image.dtype} {image.shape}"
                    )
            if len({len(v) for v in images.values()}) > 1:
                sizes = {s: len(v) for s, v in images.items()}
                raise ValueError(f"contact head {self.card.name!r} reads one batch size, got {sizes}")
            return images
        window = np.asarray(observation[WINDOW_KEY], dtype=np.float32)
        window = window if window.ndim == 3 else window[None]
        if window.shape[1:] != (self.window, self.layout.size):
            raise ValueError(
                f"contact head {self.card.name!r} reads windows (B, {self.window}, {self.layout.size}) "
                f"under {WINDOW_KEY!r}, got shape {np.shape(observation[WINDOW_KEY])}"
            )
        return {WINDOW_KEY: np.ascontiguousarray(window)}

    def export_onnx(self, path: str | Path) -> Path:
        """Write this head as one ONNX graph: its inputs in, per-foot probabilities out.

        The inputs are named by their observation keys (:attr:`inputs`): the PI images, uint8
        ``(B, 3, H, W)``, or the raw window, float32 ``(B, w, n_features)``, with any ``B``; the output
        ``contact`` is ``(B, n_legs)`` float32, in :attr:`legs` order; the card, with its
        :attr:`control_dt`, is in the graph's metadata under ``pi_gym_card``. Run it with onnxruntime alone
        (``docs/contact.md``).

        Example:
            >>> import tempfile, onnxruntime
            >>> head = ContactHead.from_pretrained("b2")
            >>> with tempfile.TemporaryDirectory() as folder:
            ...     path = head.export_onnx(Path(folder) / "b2.onnx")
            ...     [i.name for i in onnxruntime.InferenceSession(path).get_inputs()][:2]
            ['joint_pos', 'joint_vel']
        """
        path = Path(path)
        path.write_bytes(self._graph())
        return path

    def _image_shape(self, signal: str) -> tuple[int, int, int]:
        """The shape of one PI of ``signal`` the head reads, ``(3, H, W)``."""
        rows, cols = self.layout.shape(signal)[:2]
        return 3, 2 * self.window * rows, 2 * self.window * cols

    def _graph(self) -> bytes:
        from .onnx import graph_bytes, head_graph

        if self.uses_pis:
            examples = {s: np.zeros((1, *self._image_shape(s)), np.uint8) for s in self.signals}
        else:
            examples = {WINDOW_KEY: np.zeros((1, self.window, self.layout.size), np.float32)}
        card = {**self.card.to_dict(), "control_dt": self.control_dt}  # the rate to sample at, resolved
        if self.robot is not None:  # the robot the graph was made for, and only its statistics
            card["robot"] = self.robot
            if self.card.normalization:
                card["normalization"] = {self.robot: self.card.normalization[self.robot]}
        return graph_bytes(head_graph(self.model, self.layout, self.temperature), examples, card)

    def predict(self, observation: dict[str, NDArray]) -> NDArray[np.float32]:
        """Per-foot contact probabilities ``(B, n_legs)`` of an observation, single or batched.

        Args:
            observation: The head's :attr:`inputs`: the PI images by signal, each ``(3, H, W)`` or
                ``(B, 3, H, W)``, or the raw window ``(w, n_features)`` or ``(B, w, n_features)`` under
                :data:`~pi_gym.sources.WINDOW_KEY` (other keys ignored).

        Raises:
            ValueError: If one of the head's inputs is missing, a PI is not uint8 of the head's shape, the
                signals' batches differ in size, or a window has another shape.

        Example:
            >>> head = ContactHead.from_pretrained("b2-mlp", backend="torch")
            >>> head.predict({WINDOW_KEY: np.zeros((2, head.window, head.layout.size), np.float32)}).shape
            (2, 4)
        """
        inputs = self._inputs(observation)
        if len(next(iter(inputs.values()))) == 0:
            return np.zeros((0, len(self.legs)), np.float32)
        if self.backend == "torch":
            x = pi_tiles(inputs, self.layout) if self.uses_pis else inputs[WINDOW_KEY]
            return self.probabilities(x)
        if self._session is None:
            from .onnx import session

            self._session = session(self._graph(), torch.get_num_threads())
        return self._session.run(None, inputs)[0]

    def dataset_inputs(
        self, dataset: RolloutDataset, robot: str, first: int | None = None, stride: int = 1
    ) -> tuple[NDArray, NDArray[np.bool_]]:
        """The model inputs of a dataset's windows and the contacts ``(N, n_legs)`` at their ends.

        PI tiles encoded with the head's bounds for ``robot`` (:meth:`RolloutDataset.pi_windows`), or raw
        windows (:meth:`RolloutDataset.raw_windows`): what :meth:`probabilities` takes.

        Raises:
            ValueError: If the head was made for another robot than ``robot``, or the dataset was opened with
                another window or other signals than the head's.
        """
        if (dataset.window, tuple(dataset.signals)) != (self.window, self.signals):
            raise ValueError(
                f"contact head {self.card.name!r} reads windows of {self.window} steps of "
                f"{list(self.signals)}, the dataset was opened with {dataset.window} steps of "
                f"{list(dataset.signals)}: open it as RolloutDataset(path, head.window, head.signals)"
            )
        if self.robot is not None and robot != self.robot:
            raise ValueError(
                f"contact head {self.card.name!r} was made for {self.robot!r}, not {robot!r}: make one "
                f"for {robot!r} with robot={robot!r}"
            )
        return model_windows(
            self.input_kind, dataset, self.bounds(robot) if self.uses_pis else None, first, stride
        )

    @torch.inference_mode()
    def probabilities(self, x: NDArray, batch_size: int = 1024) -> NDArray[np.float32]:
        """Per-foot probabilities ``(N, n_legs)`` of model inputs, in torch, in batches of ``batch_size``.

        The torch backend's path: PI tiles ``(N, n_tiles, 3, 2w, 2w)`` (:func:`~pi_gym.datasets.pi_tiles`)
        or raw windows ``(N, w, n_features)``, as :meth:`dataset_inputs` gives them.
        """
        if len(x) == 0:
            return np.zeros((0, len(self.legs)), np.float32)
        logits = batched_logits(self.model, torch.from_numpy(np.ascontiguousarray(x)), batch_size)
        return contact_probabilities(logits, len(self.legs), self.temperature).numpy().astype(np.float32)


def load_contact_head(contact_head: str | Path | ContactHead, env: gym.Env | None = None) -> ContactHead:
    """A contact head from its bundled name or directory, or the head itself.

    A head that is made for one robot (:attr:`ModelCard.made_per_robot`) is made for ``env``'s robot, where
    pi-gym can tell it. The wrappers import this module only when a head is asked for, so they run without
    torch.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> load_contact_head("quadrupeds-mlp", LocomotionEnv("go2")).robot
        'go2'
    """
    if isinstance(contact_head, ContactHead):
        return contact_head
    model, card = load_model(contact_head)
    robot = robot_name(env) if env is not None and card.made_per_robot else None
    return ContactHead(model, card, robot=robot)
