"""Train CGNet on a generated command-grasp dataset (or tiny synthetic scenes).

    python -m cgnet.train --data DIR --out RUN_DIR [--config small|resnet50] [--set KEY=VALUE]
                          [--steps N] [--resume] [--seed S] [--tiny] [--lr LR] [--batch B]
                          [--threads T] [--device cpu|cuda|auto]
    torchrun --nproc_per_node N -m cgnet.train ...   # DistributedDataParallel, N processes

A step is one Adam update on ``--batch`` scenes (default 1, the paper's batch),
each scene with all its commands (one backbone pass per scene). The loss is
the sum of the four stage losses, plus for the small net an auxiliary
object-category loss on the ROI features (``--category-weight``, default 1;
0 = the paper's losses only): trained from scratch without it the command
features collapse to a constant and the network never follows the command
(docs/cgnet_network.md). On a machine where other processes keep the cores
busy, ``--threads 1`` is many times faster than 2. RUN_DIR gets::

    log.jsonl   one line per --log-every steps (losses, lr, steps/s) and per validation
    loss.png    the losses and the validation R@1 / no-target success against the step
    last.pt     the training state every --ckpt-every steps (model, optimizer, step, rng)
    model.pt    the final weights-only checkpoint (float16), for cgnet.evaluate / the demo

``--init CKPT`` starts from the weights of a checkpoint (its config and
vocabulary, which must be the data's; a fresh optimizer and step 0) rather
than from random weights. ``--schedule cosine`` decays the lr from the base
to 1/50 of it over the run (after the warm-up); ``constant`` (the default)
keeps it. ``--target-weight W`` weighs the on-target orientation labels of the
classification loss (``CGNetConfig.box_target_weight``; 1 = the paper).
``--object-hue P`` turns each object's hue at random with probability P in
augmentation (``cgnet.data.augment.turn_object_hues``; 0 = off);
``--object-tone A`` scales each object's saturation and value by factors in 1 +- A
(``cgnet.data.augment.scale_object_tones``; 0 = off); ``--support P`` draws a flat
support under each object with probability P (``cgnet.data.augment.lay_on_supports``;
0 = off);
``--stacked-repeat K`` shows each on-top and partly covered scene K times per epoch.
``--data`` given more than once trains on the train splits of all those datasets
together (one vocabulary; e.g. the default set plus one generated with
``--stacked-share 1``).

The network is ``CGNetConfig.named(--config)`` with ``--set KEY=VALUE`` overrides of its
fields (repeatable; a tuple as ``16,32,64,128,64``, ``none`` for None): e.g. the shipped
network is ``--config small --set backbone_widths=16,32,64,128,64 --set backbone_blocks16=4
--set roi_stride=8`` (``cgnet/recipe.json``). With ``--init`` the network is the
checkpoint's, so ``--set`` is an error there.

``--device`` (default cpu; ``auto`` = cuda where there is one) is where the network
trains. Under ``torchrun`` (RANK, WORLD_SIZE, LOCAL_RANK in the environment) every
process trains a DistributedDataParallel replica (gloo on CPU, nccl on CUDA, one GPU a
process by LOCAL_RANK): each step every rank takes ``--batch`` scenes of its own, the
ranks' shares interleaved in the one seeded scene order (DistributedSampler's split), so
a step sees ``--batch`` x WORLD_SIZE scenes, and the averaged gradients make one update.
Only rank 0 validates and writes the log, the plot and the checkpoints (the losses it logs
are its own); the same seed and world size give the same run, and ``--resume`` restores
every rank's random state. The ResNet-50 network on GPUs::

    torchrun --nproc_per_node 4 -m cgnet.train --config resnet50 --device cuda \
        --imagenet resnet50.pth --data data/cgnet_v3 --out runs/r50

``--resume`` continues from RUN_DIR/last.pt (same data order, augmentation and
random state); without it an existing run is an error. Validation: R@1 and
no-target success on the first --val-samples samples of the test split (of
``--val-data DIR`` when given: a separately generated set keeps the test split
out of model selection). ``--tiny``
trains the small net at 128 px on synthetic scenes for a few steps (tests).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import torch
from torch import nn
from tqdm import tqdm

from cgnet.checkpoint import (
    CheckpointError,
    load_weights,
    read_checkpoint,
    save_checkpoint,
    split_settings,
)
from cgnet.commands import registry_aliases
from cgnet.data.records import STACKED, DataError
from cgnet.evaluate import evaluate_scenes
from cgnet.model import CGNet, CGNetConfig, ConfigError
from cgnet.model.grasp_head import IGNORED_CATEGORY
from cgnet.vocab import Vocabulary

DEFAULT_LR = {"resnet50": 1e-4, "small": 1e-3}  # paper; the small net learns from scratch
# Weight of the auxiliary object-category loss (CGNetConfig.box_category_classes): the
# paper has none (ImageNet features know objects); from scratch the command features
# collapse to a constant without it (see docs/cgnet_network.md).
DEFAULT_CATEGORY_WEIGHT = {"resnet50": 0.0, "small": 1.0}
LAST, FINAL, LOG, PLOT = "last.pt", "model.pt", "log.jsonl", "loss.png"
# the config fields --set may change on top of an --init checkpoint's network: what the
# head is trained to find and the anchors of the RPN (cgnet.baselines' networks)
INIT_SETTABLE = ("box_task", "rpn_anchor_sizes", "rpn_aspect_ratios")
DEVICES = ("cpu", "cuda", "auto")


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation and bookkeeping of one run (the network's own settings: CGNetConfig).

    ``lr`` None = ``DEFAULT_LR`` of the network; ``warmup`` steps ramp the lr linearly
    from 0; ``clip_norm`` caps the gradient norm (0 = off); ``category_weight`` None =
    ``DEFAULT_CATEGORY_WEIGHT`` of the network (0 = no auxiliary category loss)."""

    steps: int = 20000
    lr: float | None = None
    batch: int = 1
    warmup: int = 200
    clip_norm: float = 10.0
    seed: int = 0
    threads: int = 2
    log_every: int = 20
    ckpt_every: int = 500
    val_every: int = 1000
    val_samples: int = 300
    category_weight: float | None = None
    target_weight: float | None = None
    schedule: str = "constant"
    init: str | None = None
    object_hue: float = 0.0
    object_tone: float = 0.0
    support: float = 0.0
    val_data: str | None = None
    stacked_repeat: int = 1

    def learning_rate(self, config: CGNetConfig) -> float:
        return self.lr if self.lr is not None else DEFAULT_LR[config.backbone]

    def category_loss_weight(self, config: CGNetConfig) -> float:
        if self.category_weight is not None:
            return self.category_weight
        return DEFAULT_CATEGORY_WEIGHT[config.backbone]


class Scenes:
    """Scene items by index, with ``set_epoch`` for augmentation (a dataset or a list)."""

    def __init__(self, get: Callable[[int], dict], n: int,
                 set_epoch: Callable[[int], None] | None = None) -> None:
        self.get, self.n, self._set_epoch = get, n, set_epoch

    def set_epoch(self, epoch: int) -> None:
        if self._set_epoch is not None:
            self._set_epoch(epoch)

    def __len__(self) -> int:
        return self.n

    def head(self, max_samples: int) -> list[dict]:
        """The first scenes holding ``max_samples`` samples (commands) together."""
        out, count = [], 0
        for i in range(self.n):
            if count >= max_samples:
                break
            out.append(self.get(i))
            count += len(out[-1]["texts"])
        return out


def scene_order(n: int, seed: int, epoch: int) -> list[int]:
    """The permutation of ``n`` scenes used in ``epoch`` (a function of seed and epoch only,
    so a resumed run sees the same order)."""
    g = torch.Generator().manual_seed(seed * 1_000_003 + epoch)
    return torch.randperm(n, generator=g).tolist()


def batch_at(scenes: Scenes, step: int, batch: int, seed: int, rank: int = 0,
             world: int = 1) -> list[dict]:
    """The scenes of training step ``step`` (0-based) for process ``rank`` of ``world``:
    a step takes ``batch`` x ``world`` positions of the seeded order, rank r every
    world-th of them from the r-th (one process: positions step x batch on)."""
    out = []
    first = step * batch * world
    for j in range(first + rank, first + batch * world, world):
        epoch, pos = divmod(j, len(scenes))
        scenes.set_epoch(epoch)
        out.append(scenes.get(scene_order(len(scenes), seed, epoch)[pos]))
    return out


SCHEDULES = ("constant", "cosine")
MIN_LR_RATIO = 0.02  # the cosine schedule's final lr / base lr


def lr_at(step: int, base: float, warmup: int, steps: int = 0,
          schedule: str = "constant") -> float:
    """The lr of 0-based ``step``: linear warm-up over ``warmup`` steps, then constant or a
    cosine from ``base`` down to ``MIN_LR_RATIO * base`` at ``steps``."""
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule {schedule!r} unknown; use one of {SCHEDULES}")
    if warmup > 0 and step < warmup:
        return base * (step + 1) / warmup
    if schedule == "constant" or steps <= warmup:
        return base
    t = min(1.0, (step - warmup) / max(1, steps - warmup))
    low = MIN_LR_RATIO * base
    return low + 0.5 * (base - low) * (1.0 + math.cos(math.pi * t))


def data_roots(data: str | Path | Sequence[str | Path] | None) -> list[Path] | None:
    """The dataset dirs of ``--data`` (one path or several; None for none)."""
    if data is None:
        return None
    return [Path(data)] if isinstance(data, (str, Path)) else [Path(d) for d in data]


def open_data(data: Path | Sequence[Path] | None, tiny: bool, cfg: TrainConfig,
              objects: bool = False) -> tuple[Scenes, Scenes | None, Vocabulary, list[str]]:
    """(train scenes, test scenes or None, vocabulary, object categories) of one or more
    dataset dirs (their train splits together; the test scenes from ``cfg.val_data`` when
    given, else from the first dir) or the tiny set. The dirs must share one vocabulary.
    Train items carry "category" [M]: each object's index in the categories (the sorted
    categories of the object registry, ``cgnet.commands.registry_aliases``; of the train
    scenes where they name others, as the synthetic ones do). With ``cfg.stacked_repeat``
    k > 1 each on-top and partly covered train scene appears k times in an epoch (scatter
    scenes once). With ``objects`` the items' grasps are their objects' boxes
    (``cgnet.data.dataset.with_object_targets``: an object-retrieval network's targets)."""
    if tiny and data is None:
        from cgnet.data.dataset import with_object_targets
        from cgnet.synthetic import COLOURS, synthetic_scenes, synthetic_vocabulary

        train = synthetic_scenes(8, seed=cfg.seed)
        test = synthetic_scenes(4, seed=cfg.seed + 1)
        if objects:
            train, test = ([with_object_targets(it) for it in s] for s in (train, test))
        return (Scenes(train.__getitem__, len(train)), Scenes(test.__getitem__, len(test)),
                synthetic_vocabulary(), list(COLOURS))
    from cgnet.data.augment import AugmentConfig
    from cgnet.data.dataset import CommandGraspDataset

    roots = data_roots(data)
    augment = AugmentConfig(object_hue=cfg.object_hue, object_tone=cfg.object_tone,
                            support=cfg.support)
    sets = [CommandGraspDataset(roots[0], "train", seed=cfg.seed, augment_config=augment,
                                object_targets=objects)]
    for root in roots[1:]:
        ds = CommandGraspDataset(root, "train", seed=cfg.seed, augment_config=augment,
                                 object_targets=objects)
        if ds.vocab != sets[0].vocab:
            raise DataError(f"{root} has another vocabulary than {roots[0]}; datasets trained "
                            "together must share one")
        sets.append(ds)
    val_data = Path(cfg.val_data) if cfg.val_data is not None else roots[0]
    try:
        test_ds = CommandGraspDataset(val_data, "test", vocab=sets[0].vocab, augment=False,
                                      object_targets=objects)
        test = Scenes(test_ds.__getitem__, len(test_ds)) if len(test_ds) else None
    except DataError:
        test = None
    order = [(d, i) for d, ds in enumerate(sets) for i, r in enumerate(ds.records)
             for _ in range(cfg.stacked_repeat if r.get("arrangement") in STACKED else 1)]
    records = [r for ds in sets for r in ds.records]
    with_categories = all("objects" in r for r in records)  # else none to learn from
    # a nameless mesh object (category "", ``objects.meshes``) has no category to learn
    named = ({o["category"] for r in records for o in r["objects"] if o["category"]}
             if with_categories else set())
    registry = set(registry_aliases())
    # every category of the object registry where the data is the generator's, so that
    # stages on sets that miss a category (a few scenes, an aimed set) index alike
    categories = sorted(registry if named and named <= registry else named)
    index = {c: k for k, c in enumerate(categories)}

    def get(k: int) -> dict:
        d, i = order[k]
        item = sets[d][i]
        if not with_categories:
            return item
        cats = [index[o["category"]] if o["category"] else IGNORED_CATEGORY
                for o in sets[d].records[i]["objects"]]
        return {**item, "category": torch.tensor(cats, dtype=torch.int64)}

    def set_epoch(epoch: int) -> None:
        for ds in sets:
            ds.set_epoch(epoch)

    return Scenes(get, len(order), set_epoch), test, sets[0].vocab, categories


def read_log(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_log(records: Sequence[dict], path: Path) -> None:
    """loss.png: each loss and the total against the step; validation on a second panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = [r for r in records if "loss" in r]
    val = [r for r in records if "val" in r]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if train:
        steps = [r["step"] for r in train]
        for key in ["loss", *sorted(k for k in train[-1] if k.startswith("loss_"))]:
            ax.plot(steps, [r.get(key) for r in train], label=key, lw=1)
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    ax.set_ylabel("loss")
    if val:
        steps = [r["step"] for r in val]
        for key in ("R@1", "no_target_success"):
            bx.plot(steps, [r["val"].get(key) for r in val], marker="o", label=key)
        bx.legend(fontsize=7)
    bx.set_xlabel("step")
    bx.set_ylabel("validation")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@dataclass(frozen=True)
class Distributed:
    """Where this process stands in a ``torchrun`` job (one process: rank 0 of 1)."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        """Rank 0: the process that validates and writes the run directory."""
        return self.rank == 0

    @classmethod
    def from_env(cls, env: dict[str, str] | None = None) -> Distributed:
        """RANK, WORLD_SIZE and LOCAL_RANK of ``env`` (default ``os.environ``), as
        ``torchrun`` sets them; absent = one process."""
        env = os.environ if env is None else env
        try:
            world = int(env.get("WORLD_SIZE", "1"))
            rank = int(env.get("RANK", "0"))
            local = int(env.get("LOCAL_RANK", str(rank)))
        except ValueError as e:
            raise ConfigError(f"RANK / WORLD_SIZE / LOCAL_RANK are not integers: {e}") from e
        if world < 1 or not 0 <= rank < world:
            raise ConfigError(f"RANK {rank} of WORLD_SIZE {world}: need 0 <= RANK < WORLD_SIZE")
        return cls(rank, world, local)


def pick_device(name: str, local_rank: int = 0) -> torch.device:
    """``cpu``, ``cuda`` (GPU ``local_rank``) or ``auto`` (cuda where there is one)."""
    if name not in DEVICES:
        raise ConfigError(f"device {name!r} unknown; use one of {DEVICES}")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ConfigError("--device cuda but torch sees no CUDA device (a CPU build of torch, "
                          "or no GPU); use --device cpu or auto")
    if local_rank >= torch.cuda.device_count():
        raise ConfigError(f"LOCAL_RANK {local_rank} but only {torch.cuda.device_count()} "
                          "CUDA devices")
    return torch.device("cuda", local_rank)


@contextmanager
def process_group(dist: Distributed, device: torch.device) -> Iterator[None]:
    """The ``torch.distributed`` group of a multi-process run (gloo on CPU, nccl on CUDA;
    rendezvous by torchrun's MASTER_ADDR / MASTER_PORT); nothing for one process."""
    if dist.world == 1:
        yield
        return
    import torch.distributed as td

    if device.type == "cuda":
        torch.cuda.set_device(device)
    td.init_process_group("nccl" if device.type == "cuda" else "gloo", rank=dist.rank,
                          world_size=dist.world)
    try:
        yield
    finally:
        td.destroy_process_group()


def to_device(items: list[dict], device: torch.device) -> list[dict]:
    """Scene items with their tensors on ``device`` (as they are on the CPU)."""
    if device.type == "cpu":
        return items
    return [{k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in it.items()}
            for it in items]


class OnDevice:
    """``detect`` of a model on another device for ``cgnet.evaluate`` (inputs moved there,
    grasps back on the CPU)."""

    def __init__(self, model: CGNet, device: torch.device) -> None:
        self.model, self.device = model, device

    def detect(self, images: list[torch.Tensor], tokens: list[torch.Tensor],
               lengths: list[torch.Tensor]) -> list[list[torch.Tensor]]:
        move = [[t.to(self.device) for t in ts] for ts in (images, tokens, lengths)]
        return [[d.cpu() for d in per_image] for per_image in self.model.detect(*move)]


class SceneLosses(nn.Module):
    """``CGNet.losses`` as a module's forward, for DistributedDataParallel to wrap."""

    def __init__(self, model: CGNet) -> None:
        super().__init__()
        self.model = model

    def forward(self, items: list[dict]) -> dict[str, torch.Tensor]:
        return self.model.losses(items)


def validate(model: CGNet, test: Scenes | None, max_samples: int,
             device: torch.device | None = None) -> dict | None:
    if test is None:
        return None
    on = model if device is None or device.type == "cpu" else OnDevice(model, device)
    metrics = evaluate_scenes(on, test.head(max_samples))
    return {k: metrics[k] for k in ("R@1", "R@5", "P@1", "no_target_success", "n_samples")}


def network_config(config: CGNetConfig, cfg: TrainConfig, categories: list[str]
                   ) -> CGNetConfig:
    """``config`` with ``cfg``'s training-only loss settings: the on-target class weight, and
    the auxiliary category loss switched on when ``cfg`` asks for it and the data names
    object categories."""
    if cfg.target_weight is not None:
        config = replace(config, box_target_weight=cfg.target_weight)
    weight = cfg.category_loss_weight(config)
    if weight <= 0:
        return config
    if not categories:
        print("cgnet.train: warning: the scene records name no object categories; training "
              "without the auxiliary category loss", file=sys.stderr)
        return config
    return replace(config, box_category_classes=len(categories), box_category_weight=weight)


def config_value(name: str, text: str, current: object) -> object:
    """The value of ``--set NAME=TEXT`` for a config field now ``current``: a tuple as
    comma-separated items of the current items' type, ``none`` for None, true / false."""
    low = text.strip().lower()
    if low == "none":
        return None
    if isinstance(current, bool):
        if low not in ("true", "false"):
            raise ConfigError(f"--set {name}={text}: true or false")
        return low == "true"
    try:
        if isinstance(current, tuple):
            kind = type(current[0]) if current else (float if "." in text else int)
            return tuple(kind(v.strip()) for v in text.split(",") if v.strip())
        if isinstance(current, (int, float, str)):
            return type(current)(text)
        return json.loads(text)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"--set {name}={text}: not a value for {name} "
                          f"(now {current!r})") from e


def config_changes(sets: Sequence[str], base: CGNetConfig) -> dict[str, object]:
    """The fields ``--set KEY=VALUE`` texts change, typed like ``base``'s values."""
    known = {f.name for f in fields(CGNetConfig)}
    changes: dict[str, object] = {}
    for item in sets:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or key not in known:
            raise ConfigError(f"--set {item!r}: KEY=VALUE with KEY a CGNetConfig field, one "
                              f"of {', '.join(sorted(known))}")
        changes[key] = config_value(key, text, getattr(base, key))
    return changes


def rng_states(dist: Distributed, device: torch.device) -> dict:
    """The random state of a training checkpoint: this process's torch (and CUDA) state,
    with every rank's in a multi-process run (a collective: every rank calls it)."""
    state = {"torch_rng": torch.get_rng_state()}
    if device.type == "cuda":
        state["cuda_rng"] = torch.cuda.get_rng_state(device)
    if dist.world > 1:
        import torch.distributed as td

        every: list[object] = [None] * dist.world
        td.all_gather_object(every, state)
        state["ranks"] = every
    return state


def restore(payload: dict, model: CGNet, opt: torch.optim.Optimizer, log_path: Path,
            dist: Distributed = Distributed(), device: torch.device | None = None) -> int:
    """Load a training checkpoint's weights, optimizer and RNG state (this rank's where
    the checkpoint has every rank's), cut the log back to its step (rank 0); returns the
    step."""
    state = payload["train"]
    load_weights(model, payload, f"{log_path.parent / LAST} does not fit its config")
    opt.load_state_dict(state["optimizer"])
    ranks = state.get("ranks")
    own = ranks[dist.rank] if ranks is not None and len(ranks) == dist.world else state
    torch.set_rng_state(own["torch_rng"])
    if device is not None and device.type == "cuda" and "cuda_rng" in own:
        torch.cuda.set_rng_state(own["cuda_rng"], device)
    step = int(state["step"])
    if dist.main:
        log = [r for r in read_log(log_path) if r["step"] <= step]
        log_path.write_text("".join(json.dumps(r) + "\n" for r in log))
    return step


def train_step(model: CGNet, opt: torch.optim.Optimizer, items: list[dict], lr: float,
               clip_norm: float, losses_of: nn.Module | None = None) -> dict[str, float]:
    """One Adam update on scene items; the losses (and their sum, "loss") as floats.
    ``losses_of`` computes the losses instead of ``model.losses`` (a DistributedDataParallel
    ``SceneLosses``, which averages the gradients over the processes)."""
    for group in opt.param_groups:
        group["lr"] = lr
    losses = model.losses(items) if losses_of is None else losses_of(items)
    loss = sum(losses.values())
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if clip_norm > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip_norm)
    opt.step()
    return {k: float(v.detach()) for k, v in {"loss": loss, **losses}.items()}


def train(out: Path, config: CGNetConfig, cfg: TrainConfig,
          data: Path | Sequence[Path] | None = None,
          tiny: bool = False, resume: bool = False, imagenet: Path | None = None,
          progress: bool = True, device: str = "cpu",
          dist: Distributed | None = None, changes: dict[str, object] | None = None) -> Path:
    """Run (or resume) training into ``out``; returns the final weights path. ``device``:
    ``pick_device``'s name; ``dist``: this process's place in a torchrun job (default
    from the environment; one process without torchrun); ``changes``: config fields set
    on top of ``cfg.init``'s network (``--set`` with ``--init``: the head's task, the
    anchors; the weights must still fit)."""
    dist = Distributed.from_env() if dist is None else dist
    where = pick_device(device, dist.local_rank)
    torch.set_num_threads(cfg.threads)
    with process_group(dist, where):
        return _train(out, config, cfg, data, tiny, resume, imagenet, progress, where, dist,
                      changes or {})


def _train(out: Path, config: CGNetConfig, cfg: TrainConfig,
           data: Path | Sequence[Path] | None, tiny: bool, resume: bool,
           imagenet: Path | None, progress: bool, device: torch.device,
           dist: Distributed, changes: dict[str, object]) -> Path:
    last, log_path = out / LAST, out / LOG
    if last.exists() and not resume:
        raise CheckpointError(f"{out} already holds a run ({LAST}); pass --resume or use "
                              "another --out")
    payload = read_checkpoint(last) if last.exists() else None
    init = read_checkpoint(cfg.init) if payload is None and cfg.init is not None else None
    refused = sorted(set(changes) - set(INIT_SETTABLE))
    if refused:
        raise ConfigError(f"--set {', '.join(refused)} with --init: the network is the "
                          f"checkpoint's; on top of it only {', '.join(INIT_SETTABLE)} can "
                          "change (the head's task and the RPN's anchors, which it retrains)")
    if payload is not None:
        config = CGNetConfig.from_dict(split_settings(payload)[0])
        other = sorted(k for k, v in changes.items() if getattr(config, k) != v)
        if other:
            raise CheckpointError(f"{last} was started with other {', '.join(other)} than "
                                  "--set gives; resume with the run's own settings")
    elif init is not None:
        config = replace(CGNetConfig.from_dict(split_settings(init)[0]), **changes)
        if cfg.category_weight is None and config.box_category_classes:
            cfg = replace(cfg, category_weight=config.box_category_weight)
    train_scenes, test_scenes, vocab, categories = open_data(
        data, tiny, cfg, objects=config.box_task == "retrieval")
    roots = data_roots(data)
    data_name = "the synthetic scenes" if roots is None else " + ".join(map(str, roots))
    if dist.main:
        out.mkdir(parents=True, exist_ok=True)
    if payload is not None and Vocabulary.from_dict(payload["vocab"]) != vocab:
        raise CheckpointError(f"{last} was trained with another vocabulary than {data_name}")
    if init is not None and Vocabulary.from_dict(init["vocab"]) != vocab:
        raise CheckpointError(f"--init {cfg.init} was trained with another vocabulary "
                              f"than {data_name}")
    named_init = init.get("categories") if init is not None else None
    if named_init and list(named_init) != list(categories):
        raise CheckpointError(f"--init {cfg.init} names other categories than {data_name} "
                              "(its category head would be relabelled)")
    if payload is None:
        config = network_config(config, cfg, categories)
    torch.manual_seed(cfg.seed)
    model = CGNet(config, len(vocab))
    if init is not None:
        load_weights(model, init, f"--init {cfg.init} does not fit this network "
                                  "(other categories or config?)")
    if payload is None and imagenet is not None and init is None:
        model.load_imagenet(str(imagenet))
    elif payload is None and init is None and config.backbone_norm == "frozen_bn":
        print("cgnet.train: warning: ResNet-50 with frozen BatchNorm but no --imagenet weights;"
              " it trains from scratch without normalisation", file=sys.stderr)
    if dist.world > 1:  # the same weights everywhere, each rank its own random stream
        torch.manual_seed(cfg.seed * 1_000_003 + 7919 * dist.rank)
    model.to(device)
    base_lr = cfg.learning_rate(config)
    opt = torch.optim.Adam(model.parameters(), lr=base_lr)
    start = 0
    if payload is not None:
        start = restore(payload, model, opt, log_path, dist, device)
    model.train()
    losses_of = None
    if dist.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        # find_unused: a step whose scenes have no positive ROI leaves heads unused
        losses_of = DistributedDataParallel(
            SceneLosses(model), device_ids=[device.index] if device.type == "cuda" else None,
            find_unused_parameters=True)
    run_args = {"train": asdict(cfg),
                "data": None if roots is None else (
                    str(roots[0]) if len(roots) == 1 else [str(r) for r in roots]),
                "tiny": tiny, "categories": categories,
                "device": device.type, "world_size": dist.world}
    if dist.main:
        (out / "config.json").write_text(json.dumps({"model": config.to_dict(), **run_args},
                                                    indent=2) + "\n")

    # the category head's class names, where it has the data's (an --init head of others
    # keeps its count; the names are then unknown)
    named_heads = categories if len(categories) == config.box_category_classes else ()
    sums: dict[str, float] = {}
    t_last, n_last = time.perf_counter(), 0
    bar = tqdm(range(start, cfg.steps), initial=start, total=cfg.steps,
               disable=not (progress and dist.main), desc="train", dynamic_ncols=True)
    with log_path.open("a") if dist.main else nullcontext() as log:
        for step in bar:
            lr = lr_at(step, base_lr, cfg.warmup, cfg.steps, cfg.schedule)
            items = to_device(batch_at(train_scenes, step, cfg.batch, cfg.seed, dist.rank,
                                       dist.world), device)
            for k, v in train_step(model, opt, items, lr, cfg.clip_norm, losses_of).items():
                sums[k] = sums.get(k, 0.0) + v
            n_last += 1
            done = step + 1
            if done % cfg.log_every == 0 or done == cfg.steps:
                now = time.perf_counter()
                rec = {"step": done, **{k: v / n_last for k, v in sums.items()}, "lr": lr,
                       "steps_per_s": n_last / (now - t_last)}
                if log is not None:
                    log.write(json.dumps(rec) + "\n")
                    log.flush()
                bar.set_postfix(loss=f"{rec['loss']:.3f}")
                sums, t_last, n_last = {}, now, 0
            if (done % cfg.val_every == 0 or done == cfg.steps) and log is not None:
                val = validate(model, test_scenes, cfg.val_samples, device)
                if val is not None:
                    log.write(json.dumps({"step": done, "val": val}) + "\n")
                    log.flush()
                    bar.set_postfix(r1=f"{val['R@1']}")
            if done % cfg.ckpt_every == 0 or done == cfg.steps:
                rng = rng_states(dist, device)  # every rank: a collective
                if dist.main:
                    save_checkpoint(last, model, vocab, train={
                        "step": done, "optimizer": opt.state_dict(), **rng,
                        "args": json.dumps(run_args)}, categories=named_heads)
                    plot_log(read_log(log_path), out / PLOT)
    final = out / FINAL
    if dist.main:
        save_checkpoint(final, model, vocab, half=True, categories=named_heads)
        plot_log(read_log(log_path), out / PLOT)
    if dist.world > 1:  # no rank leaves before the files are written
        import torch.distributed as td

        td.barrier()
    return final


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, action="append", default=None,
                   help="dataset directory (cgnet.data); given twice or more, their train "
                        "splits are trained on together")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--config", choices=("small", "resnet50"), default="small")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a CGNetConfig field of --config (repeatable; a tuple as "
                        "16,32,64,128,64; with --init, on top of its network: "
                        "box_task=agnostic, rpn_anchor_sizes=24,56,120)")
    p.add_argument("--steps", type=int, default=None, help="total steps (default 20000; "
                   "--tiny: 30)")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tiny", action="store_true",
                   help="small net at 128 px on synthetic scenes unless --data is given")
    p.add_argument("--lr", type=float, default=None,
                   help=f"Adam learning rate (default {DEFAULT_LR})")
    p.add_argument("--batch", type=int, default=1,
                   help="scenes per step (per process under torchrun)")
    p.add_argument("--warmup", type=int, default=None, help="linear lr warm-up steps")
    p.add_argument("--threads", type=int, default=2, help="torch threads (per process)")
    p.add_argument("--device", choices=DEVICES, default="cpu",
                   help="where to train (default cpu; auto = cuda where there is one)")
    p.add_argument("--log-every", type=int, default=None)
    p.add_argument("--ckpt-every", type=int, default=None)
    p.add_argument("--val-every", type=int, default=None)
    p.add_argument("--val-samples", type=int, default=300)
    p.add_argument("--image-size", type=int, default=None, help="network input size [px]")
    p.add_argument("--roi-stride", type=int, default=None, choices=(8, 16),
                   help="stride of the map the ROIs are pooled from (small config; default 16)")
    p.add_argument("--imagenet", type=Path, default=None,
                   help="torchvision resnet50 ImageNet state dict (.pth) for --config resnet50")
    p.add_argument("--category-weight", type=float, default=None,
                   help="auxiliary object-category loss weight (default "
                        f"{DEFAULT_CATEGORY_WEIGHT}; 0 = off, the paper)")
    p.add_argument("--target-weight", type=float, default=None,
                   help="weight of the on-target orientation labels in the classification "
                        "loss (default 1 = the paper)")
    p.add_argument("--schedule", choices=SCHEDULES, default="constant",
                   help="lr schedule after the warm-up (default constant)")
    p.add_argument("--init", type=Path, default=None,
                   help="start from this checkpoint's weights (step 0, new optimizer)")
    p.add_argument("--object-hue", type=float, default=0.0,
                   help="chance per object of a random hue turn in augmentation (default 0)")
    p.add_argument("--object-tone", type=float, default=0.0,
                   help="each object's saturation and value scaled by factors in 1 +- TONE in "
                        "augmentation (default 0)")
    p.add_argument("--support", type=float, default=0.0,
                   help="chance that each object gets a flat support drawn under it in "
                        "augmentation (default 0)")
    p.add_argument("--stacked-repeat", type=int, default=1,
                   help="each on-top / partly covered train scene this many times per epoch "
                        "(default 1)")
    p.add_argument("--val-data", type=Path, default=None,
                   help="validate on this dataset's test split (default: --data's)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.data is None and not args.tiny:
        p.error("--data DIR is needed (or --tiny)")
    if args.stacked_repeat < 1:
        p.error(f"--stacked-repeat must be >= 1, got {args.stacked_repeat}")
    tiny = args.tiny
    defaults = ({"steps": 30, "warmup": 5, "log_every": 5, "ckpt_every": 10, "val_every": 10}
                if tiny else {"steps": 20000, "warmup": 200, "log_every": 20,
                              "ckpt_every": 500, "val_every": 1000})
    chosen = {k: getattr(args, k) if getattr(args, k) is not None else v
              for k, v in defaults.items()}
    cfg = TrainConfig(lr=args.lr, batch=args.batch, seed=args.seed, threads=args.threads,
                      val_samples=args.val_samples, category_weight=args.category_weight,
                      target_weight=args.target_weight, schedule=args.schedule,
                      object_hue=args.object_hue, object_tone=args.object_tone,
                      support=args.support,
                      val_data=None if args.val_data is None else str(args.val_data),
                      stacked_repeat=args.stacked_repeat,
                      init=None if args.init is None else str(args.init), **chosen)
    overrides = {}
    if args.image_size or tiny:
        overrides["image_size"] = args.image_size or 128
    if args.roi_stride:
        overrides["roi_stride"] = args.roi_stride
    try:
        base = CGNetConfig.named(args.config, **overrides)
        changes = config_changes(args.sets, base)
        # a new network takes the changes; an --init one takes them on top of its own
        config, changes = (base, changes) if args.init is not None else (
            replace(base, **changes), {})
        dist = Distributed.from_env()
        final = train(args.out, config, cfg, args.data, tiny, args.resume, args.imagenet,
                      progress=not args.no_progress, device=args.device, dist=dist,
                      changes=changes)
    except (CheckpointError, DataError, ConfigError) as e:
        print(f"cgnet.train: {e}", file=sys.stderr)
        return 2
    if dist.main:
        print(f"weights: {final}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
