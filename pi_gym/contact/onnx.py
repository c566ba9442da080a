"""A contact head as one ONNX graph (its inputs in, per-foot probabilities out) and its onnxruntime session.

The graph holds everything :meth:`~pi_gym.contact.ContactHead.predict` does after encoding: cutting the leg
grids into tiles, the model, the temperature and the per-foot marginals. A ``LightCNN`` head's graph cuts no
tiles (:class:`PatchHeadGraph`): its patch convolution runs on each whole image, which computes the same
with a tenth of the nodes at about half the cost (``benchmarks/contact_head.py``). Its inputs are the PI
images the head reads, named by their observation keys (``uint8``, ``(B, 3, H, W)``, any ``B``), or for a
head of raw windows (:class:`WindowHeadGraph`) the window ``proprio_window`` (``float32``,
``(B, w, n_features)``); its output ``contact`` is ``(B, n_legs)`` float32. The head's card is stored in
the graph's metadata (``pi_gym_card``), so a robot needs only the ``.onnx`` file, onnxruntime and numpy
(``docs/contact.md``). Needs the ``onnx`` extra (``pip install pi-gym[onnx]``).
"""

from __future__ import annotations

import io
import json
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from ..datasets.tiles import pi_tiles, tile_names
from ..extras import require
from ..signals import SIGNALS, Layout
from ..sources import WINDOW_KEY
from .inputs import ModelInput
from .models import LightCNN, contact_probabilities

if TYPE_CHECKING:
    import onnxruntime

OUTPUT = "contact"
"""Name of the graph's output."""
CARD_KEY = "pi_gym_card"
"""Metadata key of the head's card (JSON) in the graph."""
OPSET = 17


class HeadGraph(nn.Module):
    """PI images by signal, in ``layout.signals`` order, to per-foot contact probabilities.

    Args:
        model: A PI-tile contact model.
        layout: Signals and morphology of the images.
        temperature: The logits are divided by it before the softmax.

    Example:
        >>> from pi_gym.contact import ContactHead
        >>> head = ContactHead.from_pretrained("b2")
        >>> graph = HeadGraph(head.model, head.layout)
        >>> graph(*(torch.zeros(2, 3, 40, 40, dtype=torch.uint8) for _ in range(4)),
        ...       *(torch.zeros(2, 3, 20, 20, dtype=torch.uint8) for _ in range(2))).shape
        torch.Size([2, 4])
    """

    def __init__(self, model: nn.Module, layout: Layout, temperature: float = 1.0) -> None:
        super().__init__()
        self.model, self.layout, self.temperature = model, layout, float(temperature)
        self.input_names: tuple[str, ...] = tuple(layout.signals)
        """The graph's inputs, in the order :meth:`forward` takes them."""
        self.eval()  # the exporter restores this mode, recursively, to the head's shared model

    def forward(self, *images: torch.Tensor) -> torch.Tensor:
        """Probabilities ``(B, n_legs)`` of the images ``(B, 3, H, W)`` of every signal."""
        tiles = pi_tiles(dict(zip(self.layout.signals, images, strict=True)), self.layout, stack=torch.stack)
        return self.probabilities(self.model(tiles))

    def probabilities(self, logits: torch.Tensor) -> torch.Tensor:
        """Per-foot probabilities of the model's logits, after the temperature."""
        return contact_probabilities(logits, len(self.layout.morphology.legs), self.temperature)


class PatchHeadGraph(HeadGraph):
    """A :class:`~pi_gym.contact.models.LightCNN` head on whole PI images, without cutting tiles.

    A patch convolution (kernel = stride = ``patch``, which divides the tile side) on a leg grid is the
    same convolution on each of its tiles, side by side; the 1x1 fusion over the tiles' maps is then a
    convolution of kernel ``grid`` dilated by the tile's map side over each signal's grid of maps (cells
    without a leg weigh zero), plus a 1x1 one over the trunk signals' maps. The 1/255 of the uint8 input is
    folded into the patch weights. Same probabilities as :class:`HeadGraph` (to float rounding) with a
    tenth of the graph's nodes.

    Example:
        >>> from pi_gym.contact import ContactHead
        >>> head = ContactHead.from_pretrained("b2")
        >>> sides = [40] * 4 + [20] * 2  # the four leg grids, the two trunk images
        >>> images = [torch.randint(0, 256, (2, 3, n, n), dtype=torch.uint8) for n in sides]
        >>> whole = PatchHeadGraph(head.model, head.layout)(*images)
        >>> bool(torch.allclose(whole, HeadGraph(head.model, head.layout)(*images), atol=1e-5))
        True
    """

    def __init__(self, model: LightCNN, layout: Layout, temperature: float = 1.0) -> None:
        super().__init__(model, layout, temperature)
        config, conv, fusion = model.config, model.encoder[0], model.fusion[0]
        channels, side = config["channels"], config["image_size"] // config["patch"]
        self.patch = nn.Conv2d(3, channels, config["patch"], stride=config["patch"])
        with torch.no_grad():
            self.patch.weight.copy_(conv.weight / 255.0)
            self.patch.bias.copy_(conv.bias)
        self.leg_signals = [s for s in layout.signals if SIGNALS[s].per_leg]
        self.trunk_signals = [s for s in layout.signals if not SIGNALS[s].per_leg]
        tile = {name: i for i, name in enumerate(tile_names(layout))}
        weight = fusion.weight.detach()[:, :, 0, 0].reshape(fusion.out_channels, len(tile), channels)
        grid = layout.morphology.grid
        legs = torch.zeros(fusion.out_channels, len(self.leg_signals), channels, *grid)
        for i, s in enumerate(self.leg_signals):
            for leg in layout.morphology.legs:
                legs[:, i, :, leg.cell[0], leg.cell[1]] = weight[:, tile[f"{s}/{leg.name}"]]
        trunk = weight[:, [tile[s] for s in self.trunk_signals]]
        self.leg_fusion = nn.Conv2d(legs.shape[1] * channels, fusion.out_channels, grid, dilation=side)
        self.trunk_fusion = nn.Conv2d(trunk.shape[1] * channels, fusion.out_channels, 1, bias=False)
        with torch.no_grad():
            self.leg_fusion.weight.copy_(legs.flatten(1, 2))
            self.leg_fusion.bias.copy_(fusion.bias)
            self.trunk_fusion.weight.copy_(trunk.flatten(1)[..., None, None])
        self.eval()

    def forward(self, *images: torch.Tensor) -> torch.Tensor:
        """Probabilities ``(B, n_legs)`` of the images ``(B, 3, H, W)`` of every signal."""
        model, parts = self.model, []
        maps = {
            s: model.encoder[1](self.patch(x.float()))
            for s, x in zip(self.layout.signals, images, strict=True)
        }
        for fuse, signals in ((self.leg_fusion, self.leg_signals), (self.trunk_fusion, self.trunk_signals)):
            if signals:
                parts.append(fuse(torch.cat([maps[s] for s in signals], 1)))
        fused = parts[0] + parts[1] if len(parts) == 2 else parts[0]
        return self.probabilities(model.head(model.fusion[1](fused)))


class WindowHeadGraph(HeadGraph):
    """A head of raw windows (:class:`~pi_gym.contact.models.WindowMLP`): the window in, probabilities out.

    Example:
        >>> from pi_gym.contact import WindowMLP
        >>> from pi_gym.morphology import Leg, Morphology
        >>> legs = Morphology("base", (Leg("L", (0, 0)), Leg("R", (0, 1))), (1, 2))
        >>> WindowHeadGraph(WindowMLP(6, 10, n_classes=4), Layout(("joint_pos",), legs))(
        ...     torch.zeros(2, 10, 6)).shape
        torch.Size([2, 2])
    """

    def __init__(self, model: nn.Module, layout: Layout, temperature: float = 1.0) -> None:
        super().__init__(model, layout, temperature)
        self.input_names = (WINDOW_KEY,)

    def forward(self, window: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        """Probabilities ``(B, n_legs)`` of raw windows ``(B, w, n_features)``."""
        return self.probabilities(self.model(window))


def head_graph(model: nn.Module, layout: Layout, temperature: float = 1.0) -> HeadGraph:
    """The graph of a head's model: :class:`PatchHeadGraph`, :class:`WindowHeadGraph` or :class:`HeadGraph`.

    A ``LightCNN`` gets the first, a model of raw windows the second, any other model of PI tiles the third.
    """
    if getattr(model, "input_kind", None) is ModelInput.RAW_WINDOWS:
        return WindowHeadGraph(model, layout, temperature)
    return (PatchHeadGraph if isinstance(model, LightCNN) else HeadGraph)(model, layout, temperature)


def graph_bytes(graph: HeadGraph, examples: dict[str, NDArray], card: dict[str, Any]) -> bytes:
    """``graph`` as a serialised ONNX model holding ``card``, traced on ``examples`` (its inputs by name)."""
    onnx = require("onnx", "onnx", "exporting a contact head to ONNX")

    signals = list(graph.input_names)
    inputs = tuple(torch.from_numpy(np.ascontiguousarray(examples[s])) for s in signals)
    buffer = io.BytesIO()
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice and tracer notes
        torch.onnx.export(
            graph, inputs, buffer, input_names=signals, output_names=[OUTPUT], opset_version=OPSET,
            dynamic_axes={name: {0: "batch"} for name in [*signals, OUTPUT]}, dynamo=False,
        )  # fmt: skip
    proto = onnx.load_from_string(buffer.getvalue())
    onnx.helper.set_model_props(proto, {CARD_KEY: json.dumps(card)})
    return proto.SerializeToString()


def session(model: bytes, threads: int) -> onnxruntime.InferenceSession:
    """An onnxruntime CPU session of a serialised ONNX model with ``threads`` intra-op threads."""
    onnxruntime = require("onnxruntime", "onnx", "running a contact head with onnxruntime")
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
    return onnxruntime.InferenceSession(model, options, providers=["CPUExecutionProvider"])
