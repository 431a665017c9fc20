"""The shape check: which category the object under a grasp is, from the height map.

    python -m cgnet.shape --data DIR [--data DIR ...] --out FILE [--epochs E]
                          [--batch B] [--lr LR] [--seed S] [--threads T] [--json FILE]
    python -m cgnet.shape --from FILE --threshold T --out FILE   # the same weights, T

Not in the paper. CGNet reads the RGB frame, and the unseen instances of the
experiments wear colours no training instance of their category wore (``objects.model``:
the two splits take disjoint halves of each palette), so a look-alike of another colour is
sometimes served for a command naming an absent category (a screwdriver for "the knife").
The camera also gives depth. A grasp candidate's surroundings in the height map (heights
above the table, colour-blind by construction) are cut out around its centre and turned
so that its closing direction is the crop's x axis (``crops``); a small CNN
(``ShapeNet``) names the category of the object there. At test a candidate is kept only
where the probability of the category the command names is at least ``threshold``
(``ShapeCheck.keep``): a check that can only drop grasps, on evidence CGNet does not use.

Training (this module's CLI) takes the train split of datasets made by
``cgnet.data.generate`` (scenes with height maps), one sample per visible ground-truth
grasp (every object weighted alike), jittered in place, angle, scale and height, and
mirrored; it reports accuracy on the test split (unseen instances) and, per threshold,
how many test-split objects' own grasps would be refused and how often another category is
taken for a test object. The weights file is a plain dict that ``torch.load(...,
weights_only=True)`` reads (``save``, ``load``).

Why hand-written: no library on PyPI classifies crops of a height map; the network is a
plain torch CNN and the crops are one ``cv2.warpAffine`` each.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional
from tqdm import tqdm

from cgnet.data.records import DataError
from cgnet.model.config import ConfigError

FORMAT = 1
CROP_PX = 128  # side of the cut-out window in frame pixels (1.7 mm each: 22 cm)
INPUT_PX = 64  # side of the network's input
HEIGHT_SCALE = 0.05  # [m] heights are divided by this
HEIGHT_CLIP = 0.3  # [m] and clipped here
THRESHOLDS = (0.01, 0.02, 0.05, 0.1, 0.2)  # reported by the CLI
SHIPPED = Path(__file__).with_name("weights") / "shape_check.pt"


class ShapeError(ConfigError):
    """A missing or unreadable shape-check weights file, a bad threshold, or data without
    height maps (a ``ConfigError``: the tools that report a bad test setting report it)."""


@dataclass(frozen=True)
class ShapeConfig:
    categories: tuple[str, ...]
    width: int = 24  # channels of the stem (doubled at each stage, to 8x)
    crop_px: int = CROP_PX
    input_px: int = INPUT_PX


def scaled(heights: np.ndarray) -> np.ndarray:
    """Heights [m] as the network reads them: clipped at ``HEIGHT_CLIP``, in units of
    ``HEIGHT_SCALE`` (float32)."""
    return np.clip(np.asarray(heights, np.float32), 0.0, HEIGHT_CLIP) / HEIGHT_SCALE


def crops(heights: np.ndarray, centres: np.ndarray, thetas: np.ndarray,
          crop_px: int = CROP_PX, input_px: int = INPUT_PX, scales: np.ndarray | None = None,
          mirror: np.ndarray | None = None, is_scaled: bool = False) -> np.ndarray:
    """Height-map windows [N, input_px, input_px] (float32, scaled) around ``centres``
    [N, 2] (x, y pixels), each turned by its grasp angle ``thetas`` [N] (degrees, the
    image convention) so that the grasp's w axis is the window's x axis; ``scales`` [N]
    widens (> 1) or narrows the window; ``mirror`` [N] flips a window's y axis. Outside
    the frame counts as the table. ``is_scaled``: ``heights`` is already ``scaled``."""
    centres = np.asarray(centres, np.float64).reshape(-1, 2)
    thetas = np.asarray(thetas, np.float64).reshape(-1)
    n = len(centres)
    scales = np.ones(n) if scales is None else np.asarray(scales, np.float64)
    mirror = np.zeros(n, bool) if mirror is None else np.asarray(mirror, bool)
    h = np.asarray(heights, np.float32) if is_scaled else scaled(heights)
    out = np.empty((n, input_px, input_px), np.float32)
    half = input_px / 2.0
    for k in range(n):
        t = np.radians(thetas[k])
        # the window's axes in the frame: u along the grasp's w axis, v across it
        s = crop_px * scales[k] / input_px  # frame pixels per window pixel
        u = np.array([np.cos(t), np.sin(t)]) * s
        v = np.array([-np.sin(t), np.cos(t)]) * s * (-1.0 if mirror[k] else 1.0)
        # frame = c + u * (i - half) + v * (j - half); warpAffine wants window -> frame
        m = np.array([[u[0], v[0], centres[k, 0] - half * (u[0] + v[0])],
                      [u[1], v[1], centres[k, 1] - half * (u[1] + v[1])]])
        out[k] = cv2.warpAffine(h, m, (input_px, input_px),
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return out


def _conv(c_in: int, c_out: int, k: int = 3, stride: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, k, stride=stride, padding=k // 2, bias=False),
            nn.BatchNorm2d(c_out), nn.ReLU(True)]


class ShapeNet(nn.Module):
    """A 5 x 5 stride-2 stem, three conv stages each halving the map (64 -> 4 pixels), a
    last conv, global average pooling and one linear layer: category logits [N, C] of
    height windows [N, 1, 64, 64] (about 40 M multiply-adds a window: the check runs on
    every kept candidate, on the CPU)."""

    def __init__(self, config: ShapeConfig) -> None:
        super().__init__()
        self.config = config
        w = config.width
        self.features = nn.Sequential(
            *_conv(1, w, 5, 2),
            *_conv(w, 2 * w), nn.MaxPool2d(2),
            *_conv(2 * w, 4 * w), nn.MaxPool2d(2),
            *_conv(4 * w, 8 * w), nn.MaxPool2d(2),
            *_conv(8 * w, 8 * w))
        self.dropout = nn.Dropout(0.2)
        self.classifier = nn.Linear(8 * w, len(config.categories))

    def forward(self, x: Tensor) -> Tensor:
        f = self.features(x).mean(dim=(2, 3))
        return self.classifier(self.dropout(f))


# the test-time views of a window: the half turn (a grasp's angle is defined mod 180) and
# the mirror, each with and without the other
VIEWS = ((False, False), (True, False), (False, True), (True, True))


class ShapeCheck:
    """A trained ``ShapeNet`` and the threshold below which a grasp is dropped."""

    def __init__(self, net: ShapeNet, threshold: float) -> None:
        if not 0.0 < threshold < 1.0:
            raise ShapeError(f"a shape-check threshold is in (0, 1), got {threshold}")
        self.net = net.eval()
        self.threshold = float(threshold)
        self.figures: dict = {}  # what the weights file says of them (``load``)
        self.categories = net.config.categories
        self.index = {c: i for i, c in enumerate(self.categories)}

    @torch.no_grad()
    def probabilities(self, heights: np.ndarray, centres: np.ndarray, thetas: np.ndarray,
                      is_scaled: bool = False) -> np.ndarray:
        """Category probabilities [N, C] of the objects under N grasps (centres [N, 2]
        in pixels, angles [N] in degrees), the mean over the four ``VIEWS``; ``heights``
        in metres, or already ``scaled``."""
        n = len(np.asarray(thetas).reshape(-1))
        if n == 0:
            return np.zeros((0, len(self.categories)), np.float32)
        cfg = self.net.config
        h = np.asarray(heights, np.float32) if is_scaled else scaled(heights)
        windows = [crops(h, centres, np.asarray(thetas) + (180.0 * half_turn), cfg.crop_px,
                         cfg.input_px, mirror=np.full(n, mirror), is_scaled=True)
                   for half_turn, mirror in VIEWS]
        x = torch.from_numpy(np.concatenate(windows))[:, None]
        p = functional.softmax(self.net(x).float(), dim=1).reshape(len(VIEWS), n, -1)
        return p.mean(0).numpy()

    def keep(self, heights: np.ndarray, centres: np.ndarray, thetas: np.ndarray,
             named: Sequence[str]) -> np.ndarray:
        """Per grasp, whether the object under it may be of a ``named`` category: the
        probabilities of the named categories together at least ``threshold``. No named
        category this check knows: every grasp is kept (bool [N])."""
        if not self.columns(named):
            return np.ones(len(np.asarray(thetas).reshape(-1)), bool)
        return self.agrees(self.probabilities(heights, centres, thetas), named)

    def columns(self, named: Sequence[str]) -> list[int]:
        return [self.index[c] for c in named if c in self.index]

    def agrees(self, probabilities: np.ndarray, named: Sequence[str]) -> np.ndarray:
        """``keep`` on probabilities [N, C] already computed (``probabilities``)."""
        cols = self.columns(named)
        if not cols:
            return np.ones(len(probabilities), bool)
        return probabilities[:, cols].sum(1) >= self.threshold


def parse_threshold(text: str | float | None) -> float | None:
    """A ``--shape-check`` value: a threshold in (0, 1), or "none" (None = off)."""
    if text is None or (isinstance(text, str) and text.strip().lower() == "none"):
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 < value < 1.0:  # nan too
        raise ShapeError("--shape-check (the shape check's threshold) takes a number in "
                         f"(0, 1) or 'none', got {text!r}")
    return value


def save(path: str | Path, net: ShapeNet, threshold: float, figures: dict) -> None:
    state = {k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}
    cfg = asdict(net.config)
    cfg["categories"] = list(cfg["categories"])
    torch.save({"format": FORMAT, "config": cfg, "state_dict": state,
                "threshold": float(threshold),
                # plain Python values only (weights_only refuses numpy scalars)
                "figures": json.loads(json.dumps(figures, default=float))}, Path(path))


def load(path: str | Path, threshold: float | None = None) -> ShapeCheck:
    """The shape check of a weights file (``save``); ``threshold`` replaces its own."""
    path = Path(path)
    if not path.is_file():
        raise ShapeError(f"shape-check weights {path} not found; train them with "
                         f"python -m cgnet.shape --data DIR --out {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        if payload.get("format") != FORMAT:
            raise ShapeError(f"{path}: shape-check format {payload.get('format')}, "
                             f"this code reads {FORMAT}")
        cfg = dict(payload["config"])
        cfg["categories"] = tuple(cfg["categories"])
        net = ShapeNet(ShapeConfig(**cfg))
        net.load_state_dict({k: v.float() if v.is_floating_point() else v
                             for k, v in payload["state_dict"].items()})
    except ShapeError:
        raise
    except Exception as e:  # torn file, a pickle weights_only refuses, other keys
        raise ShapeError(f"{path}: not a shape-check weights file ({e})") from e
    check = ShapeCheck(net, payload["threshold"] if threshold is None else threshold)
    check.figures = dict(payload.get("figures", {}))
    return check


# ------------------------------------------------------------------ training data
@dataclass
class Samples:
    """Every visible ground-truth grasp of a split: the scene's height map (index into
    ``heights``), its centre and angle, its object's category and the object's key."""

    heights: list[np.ndarray]  # ``scaled``, float16
    scene: np.ndarray  # [N]
    centre: np.ndarray  # [N, 2]
    theta: np.ndarray  # [N]
    label: np.ndarray  # [N]
    weight: np.ndarray  # [N]: 1 / grasps of its object (every object counts alike)
    arrangement: np.ndarray  # [N] str: scatter / on_top / covered / under (its role)
    obj: np.ndarray  # [N] an object id unique over the split


def read_samples(roots: Sequence[str | Path], split: str,
                 categories: Sequence[str]) -> Samples:
    from cgnet.data.records import read_heights, read_index

    index = {c: i for i, c in enumerate(categories)}
    heights, scene, centre, theta, label, weight, role, obj = [], [], [], [], [], [], [], []
    n_obj = 0
    for root in roots:
        records = read_index(root, split)
        for r in tqdm(records, desc=f"{Path(root).name} {split}", unit="scene"):
            if "heights" not in r:
                raise ShapeError(f"{root}: scene {r['scene_id']} has no height map; make "
                                 "the set again with this cgnet.data.generate")
            s = len(heights)
            heights.append(scaled(read_heights(Path(root) / r["heights"])).astype(np.float16))
            owner = np.asarray(r["owner"], int)
            grasps = np.asarray(r["grasps"], float).reshape(-1, 5)
            for i, o in enumerate(r["objects"]):
                mine = np.flatnonzero(owner == i)
                if not len(mine) or not o["category"]:  # a nameless shape: no category
                    continue
                if r["arrangement"] == "scatter":
                    what = "scatter"
                elif i == r["arrangement_target"]:
                    what = r["arrangement"]
                else:
                    what = "under" if o.get("under") else "scatter"
                for g in mine:
                    scene.append(s)
                    centre.append(grasps[g, :2])
                    theta.append(grasps[g, 2])
                    label.append(index[o["category"]])
                    weight.append(1.0 / len(mine))
                    role.append(what)
                    obj.append(n_obj)
                n_obj += 1
    if not scene:
        raise ShapeError(f"no {split} grasps in {', '.join(map(str, roots))}")
    return Samples(heights, np.asarray(scene), np.asarray(centre), np.asarray(theta),
                   np.asarray(label), np.asarray(weight), np.asarray(role), np.asarray(obj))


def batch_windows(data: Samples, idx: np.ndarray, rng: np.random.Generator | None,
                  cfg: ShapeConfig) -> np.ndarray:
    """Windows [B, 1, S, S] of samples ``idx``; with ``rng`` jittered (centre +-8 px,
    angle +-12 deg, half turn, mirror, scale +-10%, heights +-8%)."""
    out = np.empty((len(idx), 1, cfg.input_px, cfg.input_px), np.float32)
    for k, i in enumerate(idx):
        c, t = data.centre[i], data.theta[i]
        scale, mirror, gain = 1.0, False, 1.0
        if rng is not None:
            c = c + rng.uniform(-8, 8, 2)
            t = t + rng.uniform(-12, 12) + 180.0 * rng.integers(2)
            scale, mirror, gain = rng.uniform(0.9, 1.1), bool(rng.integers(2)), rng.uniform(
                0.92, 1.08)
        w = crops(data.heights[data.scene[i]], c[None], np.array([t]), cfg.crop_px,
                  cfg.input_px, np.array([scale]), np.array([mirror]), is_scaled=True)
        out[k, 0] = w[0] * gain
    return out


# ------------------------------------------------------------------ training
@torch.no_grad()
def evaluate(net: ShapeNet, data: Samples, test_objects: Sequence[str]) -> dict:
    """Accuracy on ``data`` (the four ``VIEWS`` averaged, as at test), per role and
    category, and per threshold: own grasps refused (p(own) < threshold; of all grasps,
    of the test objects') and the test objects' grasps some other category would keep
    (p >= threshold for another category)."""
    check = ShapeCheck(net, 0.5)
    probs = []
    for s in range(len(data.heights)):
        sel = np.flatnonzero(data.scene == s)
        if len(sel):
            probs.append((sel, check.probabilities(data.heights[s], data.centre[sel],
                                                   data.theta[sel], is_scaled=True)))
    p = np.zeros((len(data.label), len(net.config.categories)), np.float32)
    for sel, q in probs:
        p[sel] = q
    cats = net.config.categories
    # one grasp's window is a sample; an object is judged by each of its grasps
    pred = p.argmax(1)
    own = p[np.arange(len(p)), data.label]
    out: dict = {"grasps": int(len(p)), "objects": int(len(np.unique(data.obj))),
                 "accuracy": float((pred == data.label).mean())}
    out["accuracy_by_role"] = {r: float((pred == data.label)[data.arrangement == r].mean())
                               for r in sorted(set(data.arrangement))}
    out["accuracy_by_category"] = {c: float((pred == data.label)[data.label == k].mean())
                                   for k, c in enumerate(cats) if (data.label == k).any()}
    test_k = [cats.index(c) for c in test_objects if c in cats]
    is_test = np.isin(data.label, test_k)
    other = p.copy()
    other[np.arange(len(p)), data.label] = 0.0
    per = {}
    for a in THRESHOLDS:
        per[str(a)] = {
            "own_refused": float((own < a).mean()),
            "own_refused_test_objects": float((own[is_test] < a).mean()),
            "own_refused_by_role": {r: float((own < a)[data.arrangement == r].mean())
                                    for r in sorted(set(data.arrangement))},
            # a test object's grasp that a command naming some other category would keep
            "test_objects_taken_for_another": float((other[is_test] >= a).any(1).mean()),
            # the mean number of other categories it would be kept for
            "other_categories_kept_per_test_grasp": float((other[is_test] >= a).sum(1).mean()),
        }
    out["thresholds"] = per
    confusions: dict[str, int] = {}
    for k in np.flatnonzero(pred != data.label):
        key = f"{cats[data.label[k]]} -> {cats[pred[k]]}"
        confusions[key] = confusions.get(key, 0) + 1
    out["confusions"] = dict(sorted(confusions.items(), key=lambda kv: -kv[1])[:20])
    return out


def train(roots: Sequence[str | Path], out: str | Path, epochs: int = 12, batch: int = 64,
          lr: float = 2e-3, seed: int = 0, threshold: float = 0.05, width: int = 24,
          progress: bool = True) -> dict:
    """Train a ``ShapeNet`` on the train splits of ``roots``, judge it on their test
    splits (unseen instances), write it with ``threshold`` to ``out``; returns the
    figures (also stored in the file)."""
    from cgnet.commands import registry_aliases
    from objects.categories.paper_objects import TEST_OBJECTS

    cats = tuple(sorted(registry_aliases()))
    cfg = ShapeConfig(categories=cats, width=width)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    data = read_samples(roots, "train", cats)
    val = read_samples(roots, "test", cats)
    net = ShapeNet(cfg)
    steps = epochs * max(1, int(data.weight.sum()) * 2 // batch)  # ~2 windows an object
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps,
                                                pct_start=0.1)
    prob = data.weight / data.weight.sum()
    labels = torch.from_numpy(data.label)
    t0, losses = time.perf_counter(), []
    net.train()
    for _ in tqdm(range(steps), desc="shape check", unit="step", disable=not progress):
        idx = rng.choice(len(prob), size=batch, p=prob)
        x = torch.from_numpy(batch_windows(data, idx, rng, cfg))
        loss = functional.cross_entropy(net(x), labels[idx], label_smoothing=0.05)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(float(loss.detach()))
    seconds = time.perf_counter() - t0
    net.eval()
    figures = {"data": [str(r) for r in roots], "train_grasps": int(len(data.label)),
               "train_objects": int(len(np.unique(data.obj))), "steps": steps,
               "batch": batch, "lr": lr, "seed": seed, "width": width,
               "train_seconds": round(seconds, 1),
               "final_loss": float(np.mean(losses[-100:])),
               "test_split": evaluate(net, val, TEST_OBJECTS)}
    save(out, net, threshold, figures)
    return figures


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", action="append", type=Path,
                   help="a cgnet.data.generate set with height maps (repeatable)")
    p.add_argument("--from", dest="source", type=Path, default=None,
                   help="instead of training, write this weights file's net and figures "
                        "with --threshold to --out (shipping: cgnet/weights/shape_check.pt)")
    p.add_argument("--out", type=Path, required=True, help="weights file to write")
    p.add_argument("--epochs", type=int, default=12,
                   help="passes of about two windows per train object")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--lr", type=float, default=2e-3, help="peak of the one-cycle schedule")
    p.add_argument("--width", type=int, default=24, help="channels of the stem")
    p.add_argument("--threshold", type=float, default=0.05,
                   help="the threshold written into the file (ShapeCheck.keep)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if (args.source is None) == (args.data is None):
        p.error("give --data DIR (train) or --from FILE (rewrite), not both")
    if not 0.0 < args.threshold < 1.0:
        p.error(f"--threshold is in (0, 1), got {args.threshold}")
    torch.set_num_threads(args.threads)
    if args.source is not None:
        try:
            check = load(args.source)
        except ShapeError as e:
            print(f"cgnet.shape: {e}", file=sys.stderr)
            return 2
        save(args.out, check.net, args.threshold, {**check.figures, "from": str(args.source)})
        print(json.dumps({"from": str(args.source), "out": str(args.out),
                          "threshold": args.threshold}))
        return 0
    try:
        figures = train(args.data, args.out, args.epochs, args.batch, args.lr, args.seed,
                        args.threshold, args.width, progress=not args.quiet)
    except (ShapeError, DataError) as e:
        print(f"cgnet.shape: {e}", file=sys.stderr)
        return 2
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    test = figures["test_split"]
    at = test["thresholds"].get(str(args.threshold), {})
    print(json.dumps({"out": str(args.out), "steps": figures["steps"],
                      "train_seconds": figures["train_seconds"],
                      "test_accuracy": round(test["accuracy"], 4),
                      "test_accuracy_by_role": {k: round(v, 4) for k, v in
                                                test["accuracy_by_role"].items()},
                      "threshold": args.threshold,
                      "own_refused": at.get("own_refused"),
                      "figures": str(args.json) if args.json else None}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
