"""CGNet inference speed on this machine: FPS of the small and the ResNet-50 configs, as JSON.

    python -m benchmarks.cgnet_fps [--configs small,resnet50] [--threads 2] [--iters 20]
        [--resnet50-iters 2] [--checkpoint PATH [--test-flips LIST] [--accept-mass M]
        [--view-rois N] [--precision P] [--precisions float32,int8]]

FPS = 1 / median time of the whole ``model.predict`` (tokenising, resizing,
normalising, backbone, command encoder, RPN, the head on the test ROIs
(``rpn_post_nms_top_n_test``, the paper's 300), the rejection rule, NMS and
the ``Grasp`` list) on a 320 x 320 synthetic image with one command, batch
1, ``--threads`` torch threads. Randomly initialised networks (or
``--checkpoint`` for the small one): an untrained RPN still sends the full
300 ROIs to the head, so the timing is the trained network's. Also printed:
parameter counts, the ROIs the head saw and the load average (other
processes on a 2-core machine slow two threads down a lot: read FPS with it). The
test-time options set the checkpoint's settings (default: its own). ``--precisions``
times the checkpoint at each precision (``cgnet.model.int8``) in one run, a frame of each
in turn, so that the machine's noise falls on all of them alike.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import numpy as np
import torch

from cgnet.checkpoint import load_checkpoint
from cgnet.evaluate import measure_fps
from cgnet.metrics import interleaved_frames_per_second
from cgnet.model import CGNet, CGNetConfig
from cgnet.model.backbone import rpn_features
from cgnet.model.threads import torch_threads
from cgnet.settings import (
    PRECISIONS,
    SettingsError,
    add_inference_options,
    inference_options,
    parse_checked,
)
from cgnet.synthetic import draw_scene, synthetic_vocabulary
from cgnet.vocab import Vocabulary


def rois_seen(model: CGNet, image: np.ndarray) -> int:
    """Proposals the head scores for ``image`` [H, W, 3]."""
    with torch.no_grad():
        batch, _ = model.eval().transform([torch.from_numpy(image.transpose(2, 0, 1).copy())])
        proposals, _ = model.rpn(batch, rpn_features(model.backbone(batch.tensors)))
    return int(proposals[0].shape[0])


def interleaved_fps(model: CGNet, vocab: Vocabulary, image: np.ndarray, text: str,
                    precisions: list[str], iters: int, threads: int) -> dict[str, dict]:
    """FPS of ``model.predict`` at each precision, timed a frame of each in turn."""
    settings = model.settings
    runs = {p: settings.with_text(precision=p) for p in precisions}

    def at(p: str):
        def call() -> None:
            model.settings = runs[p]
            model.predict(image, text, vocab)
        return call

    try:
        with torch_threads(threads):
            return interleaved_frames_per_second({p: at(p) for p in precisions}, iters)
    finally:
        model.settings = settings


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", default="small,resnet50")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--iters", type=int, default=20, help="timed runs of the small config")
    p.add_argument("--resnet50-iters", type=int, default=2, help="timed runs of resnet50")
    p.add_argument("--checkpoint", default=None, help="weights for the small config")
    p.add_argument("--precisions", default=None, metavar="LIST",
                   help="with --checkpoint: also time it at each of these precisions "
                        "(float32,int8), a frame of each in turn")
    add_inference_options(p)
    args = parse_checked(p, argv)
    precisions = [] if args.precisions is None else args.precisions.split(",")
    if precisions and not args.checkpoint:
        p.error("--precisions times a checkpoint: give --checkpoint")
    if any(x not in PRECISIONS for x in precisions):
        p.error(f"--precisions {args.precisions!r}: of {', '.join(PRECISIONS)}")
    settings = {k: v for k, v in inference_options(args).items() if v is not None}
    if settings and not args.checkpoint:
        p.error("the test-time options set a checkpoint's settings: give --checkpoint")
    torch.manual_seed(0)
    scene = draw_scene(np.random.default_rng(0), size=320, n_objects=3)
    text = scene.texts[0]
    results = {}
    for name in args.configs.split(","):
        if name == "small" and args.checkpoint:
            ckpt = load_checkpoint(args.checkpoint)
            model, vocab = ckpt.model, ckpt.vocab
            try:
                model.settings = model.settings.with_text(**settings)
            except SettingsError as e:  # e.g. int8 asked of weights without ranges
                p.error(str(e))
            if "int8" in precisions and model.int8_ranges is None:
                p.error(f"{args.checkpoint} has no int8 ranges to time int8 with "
                        "(python -m cgnet.ship --calibrate DATA)")
        else:
            vocab = synthetic_vocabulary()
            model = CGNet(CGNetConfig.named(name), len(vocab)).eval()
        iters = args.resnet50_iters if name == "resnet50" else args.iters
        with torch_threads(args.threads):
            n_rois = rois_seen(model, scene.image)
        timing = measure_fps(model, vocab, scene.image, text, iters=iters,
                             warmup=1 if name == "resnet50" else 3, threads=args.threads)
        results[name] = {**timing, "params": model.num_parameters(),
                         "params_backbone": sum(x.numel() for x in model.backbone.parameters()),
                         "params_roi_head": sum(x.numel() for x in
                                                model.grasp_head.roi_features.parameters()),
                         "rois": n_rois, "image": [320, 320],
                         "weights": args.checkpoint if name == "small" and args.checkpoint
                         else "random init",
                         **({"settings": settings} if name == "small" and settings else {})}
        if name == "small" and precisions:
            results[name]["precisions"] = interleaved_fps(
                model, vocab, scene.image, text, precisions, iters, args.threads)
    print(json.dumps({"torch": torch.__version__, "cpu_count": os.cpu_count(),
                      "machine": platform.processor() or platform.machine(),
                      "loadavg_1min": os.getloadavg()[0], "configs": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
