"""Int8 inference on the CPU (``InferenceSettings.precision = "int8"``).

Every convolution but the image's first two and the ROI map's block runs as an int8
convolution (``torch.ao.nn.quantized.Conv2d``: per-channel symmetric weights, per-tensor
activations, PyTorch's fbgemm / x86 / qnnpack kernels), and the ROI head's FC layers and
the command encoder as dynamically quantized ones (``torch.ao.quantization.
quantize_dynamic``); the group norms, residual sums, the RPN, ROI align and the fused
head (f_red, the class and box layers, whose decision between a grasp and "not this
object" int8 upset) stay float32. A convolution's input and output ranges are measured
once on camera frames (``calibrate``, PyTorch's default x86 observers: histograms, 7-bit
activations so that the kernels without VNNI cannot saturate) and travel in the
checkpoint (``"int8"``). The int8 modules are a twin of the float ones built from them
(``Int8Twin``), so the float weights stay what is trained and saved, and ``precision =
"float32"`` gives the float network's numbers exactly.

Written here rather than with ``torch.ao.quantization.quantize_fx``: FX's convert needs
its own observer names to reload calibrated ranges, and the networks' ROI heads are not
traceable (data-dependent ROI counts); the per-convolution wrapper is what FX builds for a
group-normed network anyway (quantise, int8 conv, dequantise around each norm).
"""

from __future__ import annotations

import contextlib
import copy
import warnings
from collections.abc import Iterable, Iterator

import torch
from torch import Tensor, nn
from torch.ao import quantization
from torch.ao.nn import quantized

from cgnet.model.backbone import MapEncoder

# per convolution: input scale, input zero point, output scale, output zero point
Calibration = dict[str, list[float]]


@contextlib.contextmanager
def _quiet_torch() -> Iterator[None]:
    """PyTorch 2.13's notices that torch.ao's eager quantization and torch.jit will move
    (the project pins 2.13, where both work; docs/decisions.md), and the tracer's note on
    group norm's size check (true of any frame: only that one), kept from the user's
    terminal."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"torch\.(ao|jit)")
        warnings.filterwarnings("ignore", message=".*quantized tensor creation")
        warnings.filterwarnings("ignore", message=r"torch\.ao\.quantization is deprecated")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning,
                                message="Converting a tensor to a Python boolean")
        yield


class CalibrationError(ValueError):
    """Int8 ranges that do not fit the network (missing or extra convolutions)."""


def quantized_parts(model: nn.Module) -> dict[str, nn.Module]:
    """The modules an int8 twin replaces, by their names in the model: the image encoder,
    the command encoder and the grasp head (with its ROI head)."""
    return {"backbone": model.backbone, "command_encoder": model.command_encoder,
            "grasp_head": model.grasp_head}


# convolutions that stay float32 (docs/decisions.md, "Speed"): the image's first two (the
# small network's stem, ResNet's conv1), whose 7-bit activations of the colour image lose
# a point and a half of test R@1, and the ROI map's block, which every ROI's features are
# pooled from (half a point)
FLOAT_CONVS = ("backbone.stem.", "backbone.conv1", "grasp_head.roi_features.map_block.")


def _convs(model: nn.Module) -> dict[str, nn.Conv2d]:
    convs = {f"{part}.{name}": m for part, module in quantized_parts(model).items()
             for name, m in module.named_modules() if isinstance(m, nn.Conv2d)}
    return {k: v for k, v in convs.items() if not k.startswith(FLOAT_CONVS)}


def calibrate(model: nn.Module, scenes: Iterable[tuple[Tensor, Tensor, Tensor]]
              ) -> Calibration:
    """The int8 ranges of ``model``'s convolutions, observed while the float network detects
    on ``scenes``: (image uint8 [3, H, W], command ids [C, L], lengths [C]) each, as
    ``CGNet.detect`` takes them, so every view the settings ask for is observed too."""
    qconfig = quantization.get_default_qconfig("x86")
    convs = _convs(model)
    with _quiet_torch():
        observers = {name: (qconfig.activation(), qconfig.activation()) for name in convs}

    def hook(name: str):
        def observe(_: nn.Module, args: tuple[Tensor, ...], out: Tensor) -> None:
            observers[name][0](args[0].detach())
            observers[name][1](out.detach())
        return observe

    settings = model.settings
    model.configure(precision="float32")
    handles = [conv.register_forward_hook(hook(name)) for name, conv in convs.items()]
    n = 0
    try:
        for image, ids, lengths in scenes:
            model.detect([image], [ids], [lengths])
            n += 1
    finally:
        for h in handles:
            h.remove()
        model.settings = settings
    if n == 0:
        raise CalibrationError("int8 calibration needs at least one scene")
    out: Calibration = {}
    for name, (obs_in, obs_out) in observers.items():
        (s_in, z_in), (s_out, z_out) = obs_in.calculate_qparams(), obs_out.calculate_qparams()
        out[name] = [float(s_in), int(z_in), float(s_out), int(z_out)]
    return out


class Int8Conv2d(nn.Module):
    """A float ``nn.Conv2d`` run in int8: the input quantised with its calibrated range,
    the int8 convolution (weights per output channel), the output dequantised."""

    def __init__(self, conv: nn.Conv2d, ranges: list[float]) -> None:
        super().__init__()
        s_in, z_in, s_out, z_out = ranges
        with _quiet_torch():
            weight_observer = quantization.get_default_qconfig("x86").weight()
        weight_observer(conv.weight.detach())
        w_scale, w_zero = weight_observer.calculate_qparams()
        q_weight = torch.quantize_per_channel(conv.weight.detach().float(), w_scale.float(),
                                              w_zero.long(), 0, torch.qint8)
        self.conv = quantized.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size,
                                     conv.stride, conv.padding, conv.dilation, conv.groups,
                                     bias=conv.bias is not None)
        self.conv.set_weight_bias(q_weight, None if conv.bias is None
                                  else conv.bias.detach().float())
        self.conv.scale, self.conv.zero_point = float(s_out), int(z_out)
        self.in_scale, self.in_zero = float(s_in), int(z_in)

    def forward(self, x: Tensor) -> Tensor:
        q = torch.quantize_per_tensor(x, self.in_scale, self.in_zero, torch.quint8)
        return self.conv(q).dequantize()


def _swap_convs(module: nn.Module, prefix: str, calibration: Calibration) -> None:
    for name, child in module.named_children():
        path = f"{prefix}.{name}"
        if isinstance(child, nn.Conv2d):
            if path in calibration:
                setattr(module, name, Int8Conv2d(child, calibration[path]))
        else:
            _swap_convs(child, path, calibration)


class Int8Twin:
    """Int8 copies of a model's ``quantized_parts``, built from its float weights and
    ``calibration``; ``CGNet`` runs them in place of the float parts when its settings ask
    for int8 (the float modules are left as they are). ``encoder`` is the image encoder with
    the ROI head's map (``MapEncoder``), traced and frozen (``torch.jit``): the same
    numbers without Python's per-module overhead, a sixth of an int8 encoder's time on two
    threads."""

    def __init__(self, model: nn.Module, calibration: Calibration, image_size: int) -> None:
        parts = {}  # ``calibration`` was checked when it was set (``CGNet.int8_ranges``)
        with _quiet_torch():
            for name, module in quantized_parts(model).items():
                twin = copy.deepcopy(module).eval()
                _swap_convs(twin, name, calibration)
                # the fused head's own FCs (f_red, the classes, the boxes) stay float: in
                # int8 a single view answered for absent objects (docs/decisions.md)
                dynamic = twin.roi_features if name == "grasp_head" else twin
                quantization.quantize_dynamic(dynamic, {nn.Linear, nn.LSTM},
                                              dtype=torch.qint8, inplace=True)
                parts[name] = twin
            self.command_encoder = parts["command_encoder"]
            self.grasp_head = parts["grasp_head"]
            with torch.no_grad():
                example = torch.zeros(1, 3, image_size, image_size).contiguous(
                    memory_format=torch.channels_last)
                encoder = MapEncoder(parts["backbone"], self.grasp_head.roi_features).eval()
                # no check_trace: the check re-runs the model and imports torch.testing
                # (1.8 s at every start); tests/test_cgnet_int8.py compares the two
                self._encoder = torch.jit.freeze(torch.jit.trace(encoder, example,
                                                                 check_trace=False))

    def encoder(self, images: Tensor) -> tuple[object, Tensor]:
        """(features, ROI map) of normalised images [B, 3, H, W], as ``MapEncoder``; the
        images are laid out channels-last first (the int8 kernels' own layout: the same
        numbers, a sixth faster)."""
        return self._encoder(images.contiguous(memory_format=torch.channels_last))


def check_calibration(model: nn.Module, calibration: Calibration) -> None:
    """``CalibrationError`` unless ``calibration`` has four numbers for exactly the model's
    int8 convolutions."""
    names = set(_convs(model))
    missing, extra = sorted(names - set(calibration)), sorted(set(calibration) - names)
    if missing or extra:
        what = [f"{label} {', '.join(v[:3])}{' ...' if len(v) > 3 else ''}"
                for label, v in (("none for", missing), ("some for unknown", extra)) if v]
        raise CalibrationError(f"int8 ranges do not fit this network ({'; '.join(what)}): "
                               "calibrate again with python -m cgnet.ship --checkpoint CKPT "
                               "--calibrate DATA")
    bad = [k for k, v in calibration.items() if len(v) != 4 or not float(v[0]) > 0
           or not float(v[2]) > 0]
    if bad:
        raise CalibrationError(f"int8 ranges of {bad[:3]} are not (scale > 0, zero point, "
                               "scale > 0, zero point)")
