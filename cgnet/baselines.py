"""The paper's baselines beside CGNet (its Table I and the robot experiments' columns).

Two more networks of CGNet's own family (``CGNetConfig.box_task``), trained on the same
data from CGNet's weights (``cgnet/recipe.json``, stages ``b01_agnostic`` and
``b02_retrieval``):

- the task-agnostic grasp detector (``agnostic.pt``): CGNet's grasp stages without the
  command, every object's grasps, each with its ROI's object-category probabilities;
- the object retrieval network (``retrieval.pt``): CGNet trained on the objects' boxes in
  place of their grasps, so that its top detection is the box of the object the command
  asks for and none means the object is not there (the paper's retrieval model, Nguyen et
  al. 2019, is a Faster R-CNN whose box classifier reads the command; this is the same
  idea on CGNet's stages).

The methods, as the paper defines them (``METHODS``):

- ``cgnet``: CGNet at its shipped settings;
- ``agn-rnd``: the task-agnostic grasps in a random order (the command is not read);
- ``ret-gr``: the cascade: the retrieval box, then the task-agnostic grasps whose centre
  lies in it, nearest the box centre first; no box means no target;
- ``cg+ret``: CGNet's grasps whose centre lies in the retrieval box, in CGNet's order;
- ``obj-gr``: the task-agnostic grasps whose ROI's most likely category is the one the
  command names, told directly (the upper bound that skips reading the command), ranked
  by grasp score times that category's probability.

Every network runs once per image whatever the commands (``Outputs``); the methods are
functions of those outputs, so a table of five methods costs three network passes.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from cgnet.checkpoint import DEFAULT_WEIGHTS, CheckpointError, load_checkpoint
from cgnet.metrics import frames_per_second
from cgnet.model import CGNet
from cgnet.model.box_ops import grasp_bounds
from cgnet.vocab import Vocabulary

WEIGHTS_DIR = DEFAULT_WEIGHTS.parent
AGNOSTIC_WEIGHTS = WEIGHTS_DIR / "agnostic.pt"
RETRIEVAL_WEIGHTS = WEIGHTS_DIR / "retrieval.pt"
METHODS = ("cgnet", "agn-rnd", "ret-gr", "cg+ret", "obj-gr")
NETWORKS = {"cgnet": ("cgnet",), "agn-rnd": ("agnostic",),
            "ret-gr": ("retrieval", "agnostic"), "cg+ret": ("cgnet", "retrieval"),
            "obj-gr": ("agnostic",)}  # the networks each method runs
# Chen et al. 2021, Table I (VMRD, GPU): R@1/3/5/10, P@1/3/5/10, FPS
PAPER_TABLE = {
    "agn-rnd": (25.4, 25.1, 26.5, 24.9, 27.0, 26.1, 25.6, 25.6, 9.1),
    "ret-gr": (63.1, 73.1, 76.5, 80.8, 67.4, 68.5, 68.3, 66.5, 4.5),
    "cgnet": (74.9, 88.2, 91.0, 93.2, 76.1, 75.3, 74.8, 72.2, 8.7),
    "cg+ret": (74.6, 86.8, 88.7, 90.1, 78.0, 77.5, 76.2, 73.3, 4.4),
}
LABELS = {"cgnet": "CGNet", "agn-rnd": "Agn-Rnd", "ret-gr": "Ret-Gr", "cg+ret": "CG+Ret",
          "obj-gr": "Obj-Gr"}


class BaselineError(ValueError):
    """A method or network that cannot be used (unknown name, wrong kind of weights)."""


@functools.cache
def registry_categories() -> tuple[str, ...]:
    """The object registry's categories, sorted: the category head's classes where a
    checkpoint does not name them (what ``cgnet.train.open_data`` trains them on)."""
    from cgnet.commands import registry_aliases

    return tuple(sorted(registry_aliases()))


def check_method(name: str) -> str:
    if name not in METHODS:
        raise BaselineError(f"method {name!r} unknown; use one of {', '.join(METHODS)}")
    return name


def box_of(rows: np.ndarray) -> np.ndarray | None:
    """The retrieval box [4] (x0, y0, x1, y1) [px]: the bounds of the retrieval network's
    top detection among ``rows`` [G, 6+]; None when it found nothing (no target)."""
    if len(rows) == 0:
        return None
    return grasp_bounds(torch.as_tensor(rows[:1, :5], dtype=torch.float32))[0].numpy()


def inside(rows: np.ndarray, box: np.ndarray | None) -> np.ndarray:
    """Mask [G] of the grasps ``rows`` [G, 5+] whose centre lies in ``box`` (borders
    included); none without a box."""
    rows = np.asarray(rows, float)
    if box is None or len(rows) == 0:
        return np.zeros(len(rows), bool)
    x, y = rows[:, 0], rows[:, 1]
    return (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])


def nearest_first(rows: np.ndarray, box: np.ndarray) -> np.ndarray:
    """``rows`` [G, 5+] ordered by the distance of their centres to the box's centre."""
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    order = np.argsort(np.hypot(rows[:, 0] - cx, rows[:, 1] - cy), kind="stable")
    return rows[order]


def agn_rnd(agnostic: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Agn-Rnd: the task-agnostic grasps [G, 6] in a random order."""
    return agnostic[rng.permutation(len(agnostic)), :6]


def ret_gr(retrieval: np.ndarray, agnostic: np.ndarray) -> np.ndarray:
    """Ret-Gr: the task-agnostic grasps [G, 6] in the retrieval box, nearest its centre
    first; [] without a box."""
    box = box_of(retrieval)
    if box is None:
        return agnostic[:0, :6]
    return nearest_first(agnostic[inside(agnostic, box), :6], box)


def cg_ret(cgnet: np.ndarray, retrieval: np.ndarray) -> np.ndarray:
    """CG+Ret: CGNet's grasps [G, 6] whose centre lies in the retrieval box."""
    return cgnet[inside(cgnet, box_of(retrieval)), :6]


def obj_gr(agnostic: np.ndarray, category: int) -> np.ndarray:
    """Obj-Gr: the task-agnostic grasps [G, 6] whose ROI reads as ``category`` (an index of
    the category head's classes) above every other, by score x that category's probability."""
    if agnostic.shape[1] <= 6:
        raise BaselineError("Obj-Gr needs the agnostic network's category probabilities "
                            "(a network trained with the category head)")
    probs = agnostic[:, 6:]
    keep = probs.argmax(axis=1) == category
    rows = agnostic[keep]
    score = rows[:, 5] * probs[keep, category]
    order = np.argsort(-score, kind="stable")
    out = rows[order, :6].copy()
    out[:, 5] = score[order]
    return out


@dataclass
class Outputs:
    """One image's network outputs for its commands: per network name, per command, the
    ranked rows [G, 6+] (the agnostic network's are the same for every command)."""

    rows: dict[str, list[np.ndarray]]


class Networks:
    """The networks the methods run, loaded once (``load``) and run once per image;
    ``categories`` names the agnostic network's category classes (Obj-Gr's)."""

    def __init__(self, models: dict[str, CGNet], vocab: Vocabulary,
                 categories: Sequence[str] = ()) -> None:
        self.models = models
        self.vocab = vocab
        self.categories = tuple(categories) or registry_categories()

    @classmethod
    def load(cls, methods: Sequence[str], cgnet: str | Path | None = None,
             agnostic: str | Path | None = None, retrieval: str | Path | None = None
             ) -> Networks:
        """The networks ``methods`` need from their checkpoints (default: the shipped
        ones); the baselines answer with one view and the paper's rejection rule."""
        paths = {"cgnet": cgnet or DEFAULT_WEIGHTS, "agnostic": agnostic or AGNOSTIC_WEIGHTS,
                 "retrieval": retrieval or RETRIEVAL_WEIGHTS}
        tasks = {"cgnet": "command", "agnostic": "agnostic", "retrieval": "retrieval"}
        needed = sorted({n for m in methods for n in NETWORKS[check_method(m)]})
        models, vocab, names = {}, None, ()
        for name in needed:
            path = Path(paths[name])
            if not path.is_file():
                raise CheckpointError(
                    f"the {name} network's weights {path} are missing; restore them with git "
                    "checkout cgnet/weights or rebuild them with make weights "
                    "(cgnet/recipe.json)")
            ckpt = load_checkpoint(path)
            if ckpt.model.config.box_task != tasks[name]:
                raise BaselineError(f"{path} is a {ckpt.model.config.box_task!r} network, "
                                    f"not the {name} network ({tasks[name]!r})")
            if vocab is not None and ckpt.vocab != vocab:
                raise BaselineError(f"{path} has another vocabulary than the other networks")
            vocab = ckpt.vocab
            if name != "cgnet":
                ckpt.model.configure(test_flips=(), accept_mass=None)
            if name == "agnostic":
                names = ckpt.categories or registry_categories()
                if len(names) != ckpt.model.config.box_category_classes:
                    raise BaselineError(
                        f"{path}: its category head has {ckpt.model.config.box_category_classes}"
                        f" classes and {'names' if ckpt.categories else 'no names'} for "
                        f"{len(ckpt.categories)}; Obj-Gr needs a head whose classes it can "
                        "name (a checkpoint cgnet.train wrote with the data's categories)")
            models[name] = ckpt.model
        if "obj-gr" in methods and not models["agnostic"].config.box_category_classes:
            raise BaselineError("Obj-Gr needs an agnostic network with a category head")
        return cls(models, vocab, names)

    def run(self, image: torch.Tensor, tokens: torch.Tensor, lengths: torch.Tensor
            ) -> Outputs:
        """Every network on one image uint8 [3, H, W] and its commands' ids [C, L]."""
        rows = {}
        for name, model in self.models.items():
            if name == "agnostic":  # the command is not read: one pass serves them all
                one = model.detect([image], [tokens[:1]], [lengths[:1]])[0][0].numpy()
                rows[name] = [one] * tokens.shape[0]
            else:
                rows[name] = [d.numpy() for d in model.detect([image], [tokens], [lengths])[0]]
        return Outputs(rows)

    def answer(self, method: str, out: Outputs, command: int, category: str | None,
               rng: np.random.Generator) -> np.ndarray:
        """The ranked grasps [G, 6] ``method`` gives for command ``command`` of ``out``;
        ``category`` is what the command names (Obj-Gr is told it, and finds nothing for
        one outside ``categories``, its classifier's; the others ignore it)."""
        check_method(method)
        rows = {name: r[command] for name, r in out.rows.items()}
        if method == "cgnet":
            return rows["cgnet"][:, :6]
        if method == "agn-rnd":
            return agn_rnd(rows["agnostic"], rng)
        if method == "ret-gr":
            return ret_gr(rows["retrieval"], rows["agnostic"])
        if method == "cg+ret":
            return cg_ret(rows["cgnet"], rows["retrieval"])
        if category not in self.categories:  # obj-gr: a class its classifier lacks
            return rows["agnostic"][:0, :6]
        return obj_gr(rows["agnostic"], self.categories.index(category))

    def run_texts(self, image: np.ndarray, texts: Sequence[str]) -> Outputs:
        """``run`` on an RGB uint8 image [H, W, 3] and command texts."""
        ids, lengths = self.vocab.encode_batch(list(texts))
        img = torch.from_numpy(np.ascontiguousarray(np.asarray(image).transpose(2, 0, 1)))
        return self.run(img, torch.from_numpy(ids), torch.from_numpy(lengths))


def method_fps(networks: Networks, method: str, image: np.ndarray, text: str,
               category: str | None, iters: int = 20, warmup: int = 3) -> dict[str, float]:
    """Frames per second of one method on one image and command: the networks it needs
    (only those) and its choice (``cgnet.metrics.frames_per_second``)."""
    subset = Networks({n: networks.models[n] for n in NETWORKS[method]}, networks.vocab,
                      networks.categories)
    rng = np.random.default_rng(0)
    return frames_per_second(
        lambda: subset.answer(method, subset.run_texts(image, [text]), 0, category, rng),
        iters, warmup)


def methods_of(text: str) -> tuple[str, ...]:
    """Methods from a comma-separated list ("all" = ``METHODS``)."""
    if text.strip() == "all":
        return METHODS
    names = tuple(m.strip() for m in text.split(",") if m.strip())
    if not names:
        raise BaselineError(f"no method in {text!r}; use all or some of {', '.join(METHODS)}")
    return tuple(check_method(m) for m in names)
