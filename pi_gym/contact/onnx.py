"""A contact head as one ONNX graph (PI images in, per-foot probabilities out) and its onnxruntime session.

The graph holds everything :meth:`~pi_gym.contact.ContactHead.predict` does after encoding: cutting the leg
grids into tiles, the model, the temperature and the per-foot marginals. Its inputs are the PI images the
head reads, named by their observation keys (``uint8``, ``(B, 3, H, W)``, any ``B``); its output
``contact`` is ``(B, n_legs)`` float32. The head's card is stored in the graph's metadata (``pi_gym_card``),
so a robot needs only the ``.onnx`` file, onnxruntime and numpy (``docs/contact.md``). Needs the ``onnx``
extra (``pip install pi-gym[onnx]``).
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

from ..datasets.tiles import pi_tiles
from ..signals import Layout
from .models import contact_probabilities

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
        self.eval()  # the exporter restores this mode, recursively, to the head's shared model

    def forward(self, *images: torch.Tensor) -> torch.Tensor:
        """Probabilities ``(B, n_legs)`` of the images ``(B, 3, H, W)`` of every signal."""
        tiles = pi_tiles(dict(zip(self.layout.signals, images, strict=True)), self.layout, stack=torch.stack)
        logits = self.model(tiles)
        if self.temperature != 1.0:
            logits = logits / self.temperature
        return contact_probabilities(logits, len(self.layout.morphology.legs))


def graph_bytes(graph: HeadGraph, examples: dict[str, NDArray[np.uint8]], card: dict[str, Any]) -> bytes:
    """``graph`` as a serialised ONNX model holding ``card``, traced on ``examples`` (images by signal)."""
    import onnx  # the onnx extra

    signals = list(graph.layout.signals)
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
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
    return onnxruntime.InferenceSession(model, options, providers=["CPUExecutionProvider"])
