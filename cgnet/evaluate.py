"""Evaluate CGNet on the test split: R@k, P@k, no-target success, FPS, a table and images.

    python -m cgnet.evaluate [--checkpoint PATH] [--data DIR] --json FILE
                             [--markdown FILE] [--images DIR] [--max-samples N]

Defaults: the shipped weights (``cgnet/weights/cgnet_small.pt``) and the
dataset at ``data/cgnet`` in the project (``python -m cgnet.data.generate
--out data/cgnet`` makes it). Metrics as ``cgnet.metrics``; FPS is the whole
``model.predict`` (tokenising, resizing and normalising, the network, the
rejection rule, NMS, building the ``Grasp`` list) on one image and one
command at a time, ``--threads`` torch threads (default 2). The JSON holds the
metrics as fractions, the FPS, the paper's numbers and what the top-ranked
grasp of the have-target samples was (``top1``: correct, no output, on another
object, on the target at the wrong angle or the wrong place); the markdown
table sets the metrics beside the paper's in percent.

    python -m cgnet.evaluate --table [--methods all] [--agnostic PATH] [--retrieval PATH]
                             --data DIR --json FILE

prints the paper's Table I instead: CGNet and its baselines (``cgnet.baselines``: Agn-Rnd,
Ret-Gr, CG+Ret, Obj-Gr) on the same split, each network run once per scene, the FPS of
each method measured back to back on one image, the paper's rows beside them; the JSON,
the table (.md) and a chart (.png) of R@1, P@1 and no-target per method.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch

from cgnet.baselines import (
    AGNOSTIC_WEIGHTS,
    LABELS,
    PAPER_TABLE,
    RETRIEVAL_WEIGHTS,
    BaselineError,
    Networks,
    method_fps,
    methods_of,
)
from cgnet.checkpoint import DEFAULT_WEIGHTS, CheckpointError, check_cgnet, load_checkpoint
from cgnet.data.records import STACKED
from cgnet.metrics import KS, frames_per_second, grasp_metrics
from cgnet.model import CGNet
from cgnet.model.threads import torch_threads
from cgnet.settings import (
    SCORES,
    SettingsError,
    add_inference_options,
    check_inference_options,
    inference_options,
)
from cgnet.vocab import Vocabulary
from objects.grasps import angle_diff, draw_grasps, is_correct

if TYPE_CHECKING:
    from cgnet.data.dataset import CommandGraspDataset

DEFAULT_DATA_DIR = Path(__file__).resolve().parents[1] / "data" / "cgnet"
TABLE_COLUMNS = [f"R@{k}" for k in KS] + [f"P@{k}" for k in KS]  # Table I's, before FPS
# Chen et al. 2021 on VMRD+C (GPU): its Table I row (cgnet.baselines) and no-target success
PAPER = {**{name: round(value / 100, 4) for name, value in zip(
    TABLE_COLUMNS, PAPER_TABLE["cgnet"][:-1], strict=True)},
    "no_target_success": 0.650, "fps": PAPER_TABLE["cgnet"][-1]}


def sample_targets(item: dict) -> list[np.ndarray]:
    """Per command of a scene item, its target's grasps [N, 5] ([0, 5] for no target)."""
    grasps, owner = item["grasps"].numpy(), item["owner"].numpy()
    return [grasps[owner == t] if t >= 0 else np.zeros((0, 5), np.float32)
            for t in item["target"].tolist()]


def command_records(item: dict) -> list[dict]:
    """Per command of a scene item, what its evaluation record holds besides ``pred``:
    scene_id, command (its index in the scene), text, target, ``gt`` (``sample_targets``)
    and the scene's grasps and owners (``top1_outcome``)."""
    scene_grasps, owner = item["grasps"].numpy(), item["owner"].numpy()
    return [{"scene_id": item["scene_id"], "command": c, "text": item["texts"][c],
             "target": int(item["target"][c]), "gt": gt, "scene_grasps": scene_grasps,
             "owner": owner} for c, gt in enumerate(sample_targets(item))]


def predict_scenes(model: CGNet, scenes: Iterable[dict], max_samples: int | None = None,
                   keep_images: int = 0) -> list[dict]:
    """One record per (scene, command): scene_id, command (its index in the scene), text,
    target, ``pred`` [K, 6] (x, y, theta, w, h, score) ranked, ``gt`` [N, 5] and ``image``
    (uint8 [3, H, W] for the first ``keep_images`` scenes, else None); one network pass
    per scene serves all its commands.
    Stops after the scene that reaches ``max_samples``."""
    records: list[dict] = []
    for n, item in enumerate(scenes):
        dets = model.detect([item["image"]], [item["commands"]], [item["lengths"]])[0]
        image = item["image"] if n < keep_images else None
        records += [{**base, "pred": dets[c].numpy(), "image": image}
                    for c, base in enumerate(command_records(item))]
        if max_samples is not None and len(records) >= max_samples:
            break
    return records


def evaluate_scenes(model: CGNet, scenes: Iterable[dict],
                    max_samples: int | None = None) -> dict[str, float | int | None]:
    """The ``cgnet.metrics.grasp_metrics`` of the model on scene items."""
    return record_metrics(predict_scenes(model, scenes, max_samples))


def record_metrics(records: Sequence[dict]) -> dict[str, float | int | None]:
    """``cgnet.metrics.grasp_metrics`` of ``predict_scenes`` records."""
    return grasp_metrics([r["pred"] for r in records], [r["gt"] for r in records])


FAILURES = ("correct", "no_output", "other_object", "target_angle", "target_place")


def top1_outcome(record: dict) -> str:
    """What the top-ranked grasp of a have-target record is: ``correct``; ``no_output``
    (rejected as absent); ``other_object`` (the ground-truth grasp nearest its centre
    belongs to another object); on the target but more than 30 deg off
    (``target_angle``) or placed or sized wrong (``target_place``, IoU <= 0.25)."""
    pred = record["pred"]
    if len(pred) == 0:
        return "no_output"
    p, gt = pred[0][:5], record["gt"]
    if is_correct(p, gt):
        return "correct"
    g = record["scene_grasps"]
    if len(g) and record["owner"][np.hypot(g[:, 0] - p[0], g[:, 1] - p[1]).argmin()] \
            != record["target"]:
        return "other_object"
    nearest = gt[np.hypot(gt[:, 0] - p[0], gt[:, 1] - p[1]).argmin()]
    return "target_angle" if angle_diff(p[2], nearest[2]) >= 30.0 else "target_place"


def failure_breakdown(records: Sequence[dict]) -> dict[str, float]:
    """Share of the have-target records per ``top1_outcome`` (``FAILURES``; sums to 1)."""
    outcomes = [top1_outcome(r) for r in records if r["target"] >= 0]
    n = max(1, len(outcomes))
    return {k: outcomes.count(k) / n for k in FAILURES}


def group_by_command(records: Sequence[dict], labels: dict[str, list[str]]
                     ) -> dict[str, list[dict]]:
    """``predict_scenes`` records grouped by a label per command (``labels``: scene_id ->
    one label per command of the scene); records of scenes without labels are left out."""
    groups: dict[str, list[dict]] = {}
    for r in records:
        scene = labels.get(r["scene_id"])
        if scene:
            groups.setdefault(scene[r["command"]], []).append(r)
    return groups


def per_category(records: Sequence[dict], named: dict[str, list[str]]) -> dict[str, dict]:
    """Per category a command names (``named``: scene_id -> the category of each of its
    commands, as the dataset's samples say): have-target records ``n_target``, their
    top-1 ``correct`` and ``no_output`` shares; no-target records ``n_no_target`` and
    their ``no_target_success``. Categories sorted by name; {} without categories."""
    groups = group_by_command(records, named)
    out = {}
    for cat in sorted(groups):
        have = [top1_outcome(r) for r in groups[cat] if r["target"] >= 0]
        absent = [len(r["pred"]) == 0 for r in groups[cat] if r["target"] < 0]
        out[cat] = {"n_target": len(have),
                    "correct": have.count("correct") / len(have) if have else None,
                    "no_output": have.count("no_output") / len(have) if have else None,
                    "n_no_target": len(absent),
                    "no_target_success": sum(absent) / len(absent) if absent else None}
    return out


def measure_fps(model: CGNet, vocab: Vocabulary, image: np.ndarray, text: str,
                iters: int = 20, warmup: int = 3, threads: int = 2) -> dict[str, float]:
    """Frames per second of ``model.predict`` (batch 1, one command) with ``threads`` torch
    threads (``cgnet.metrics.frames_per_second``)."""
    with torch_threads(threads):
        fps = frames_per_second(lambda: model.predict(image, text, vocab), iters, warmup)
    return {**fps, "threads": threads}


def markdown_table(metrics: dict, fps: float | None, label: str) -> str:
    """The paper's layout: R@k, P@k, no-target success [%] and FPS, paper row first."""
    cols = [f"R@{k}" for k in KS] + [f"P@{k}" for k in KS] + ["no_target_success"]
    head = "| Method | " + " | ".join(c.replace("no_target_success", "No-target") for c in cols)
    lines = [head + " | FPS |", "|---" * (len(cols) + 2) + "|"]

    def pct(v: float | None) -> str:
        return "—" if v is None else f"{100 * v:.1f}"

    lines.append("| CGNet (paper, VMRD+C, GPU) | " + " | ".join(pct(PAPER[c]) for c in cols)
                 + f" | {PAPER['fps']} |")
    fps_s = "—" if fps is None else f"{fps:.1f}"
    lines.append(f"| {label} | " + " | ".join(pct(metrics.get(c)) for c in cols)
                 + f" | {fps_s} |")
    return "\n".join(lines) + "\n"


def predict_methods(networks: Networks, data: CommandGraspDataset, methods: Sequence[str],
                    max_samples: int | None = None, seed: int = 0, progress: bool = True
                    ) -> dict[str, list[dict]]:
    """Per method, one ``predict_scenes``-style record per (scene, command) of ``data``
    (its ``pred`` the method's ranked grasps), from one pass of each network per scene
    (``cgnet.baselines``); Obj-Gr is told the category each sample names; Agn-Rnd draws
    from ``seed``."""
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    records: dict[str, list[dict]] = {m: [] for m in methods}
    n = 0
    for i in tqdm(range(len(data)), desc="scenes", disable=not progress, dynamic_ncols=True):
        item = data[i]
        out = networks.run(item["image"], item["commands"], item["lengths"])
        named = [smp.get("category") for smp in data.records[i]["samples"]]
        for c, base in enumerate(command_records(item)):
            for m in methods:
                records[m].append({**base, "pred": networks.answer(m, out, c, named[c], rng)})
            n += 1
        if max_samples is not None and n >= max_samples:
            break
    return records


def methods_table(results: dict[str, dict]) -> str:
    """Table I's layout: each method's row under the paper's (where it has one)."""
    cols = TABLE_COLUMNS
    head = ("| Method | " + " | ".join(cols) + " | No-target | FPS |\n"
            + "|---" * (len(cols) + 3) + "|")
    lines = [head]
    for m, r in results.items():
        paper = PAPER_TABLE.get(m)
        if paper is not None:
            nt = f"{100 * PAPER['no_target_success']:.1f}" if m == "cgnet" else "-"
            lines.append(f"| {LABELS[m]}, paper (VMRD, GPU) | "
                         + " | ".join(f"{v:.1f}" for v in paper[:-1]) + f" | {nt} | {paper[-1]} |")
        vals = [r["metrics"][c] for c in cols] + [r["metrics"]["no_target_success"]]
        lines.append(f"| **{LABELS[m]}**, this (sim, CPU) | "
                     + " | ".join("-" if v is None else f"{100 * v:.1f}" for v in vals)
                     + f" | {r['fps']['fps']:.1f} |")
    return "\n".join(lines) + "\n"


def save_methods_chart(results: dict[str, dict], path: Path) -> Path:
    """Table I as a picture: R@1, P@1 and no-target success per method, the paper's R@1
    and P@1 as marks where it reports them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = [("R@1", "R@1", 0), ("P@1", "P@1", 4), ("no-target", "no_target_success", None)]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.8 / len(measures)
    names = list(results)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (label, key, paper_at) in enumerate(measures):
        xs = [i + (j - 1) * width for i in range(len(names))]
        ax.bar(xs, [100 * (results[m]["metrics"][key] or 0) for m in names], width,
               label=label, color=colours[j])
        if paper_at is not None:
            marks = [(x, PAPER_TABLE[m][paper_at]) for x, m in zip(xs, names, strict=True)
                     if m in PAPER_TABLE]
            ax.scatter([x for x, _ in marks], [v for _, v in marks], marker="_", s=300,
                       color="black", label="paper" if j == 0 else None, zorder=3)
    ax.set_xticks(range(len(names)), [LABELS[m] for m in names])
    ax.set_ylabel("%")
    ax.set_ylim(0, 100)
    ax.set_title("CGNet and the paper's baselines on the simulated test split")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def apply_options(model: CGNet, args: argparse.Namespace) -> bool:
    """Put ``--box-score`` and the inference options on ``model``; False (the reason
    printed) where its weights cannot answer so, e.g. int8 asked of weights shipped
    without int8 ranges."""
    try:
        model.settings = model.settings.with_text(score=args.box_score,
                                                  **inference_options(args))
    except SettingsError as e:
        print(f"cgnet.evaluate: {e}", file=sys.stderr)
        return False
    return True


def table_main(args: argparse.Namespace) -> int:
    """``--table``: every method of ``--methods`` on the same split, FPS back to back."""
    from cgnet.data.dataset import CommandGraspDataset
    from cgnet.data.records import DataError

    torch.set_num_threads(args.threads)
    try:
        methods = methods_of(args.methods)
        networks = Networks.load(methods, args.checkpoint, args.agnostic, args.retrieval)
        data = CommandGraspDataset(args.data, args.split, vocab=networks.vocab, augment=False)
    except (BaselineError, CheckpointError, DataError) as e:
        print(f"cgnet.evaluate: {e}", file=sys.stderr)
        return 2
    if len(data) == 0:
        print(f"cgnet.evaluate: no {args.split} scenes in {args.data}", file=sys.stderr)
        return 2
    if "cgnet" in networks.models:
        model = networks.models["cgnet"]
        if not apply_options(model, args):
            return 2
    records = predict_methods(networks, data, methods, args.max_samples)
    first = data[0]
    image = first["image"].permute(1, 2, 0).numpy()
    category = data.records[0]["samples"][0].get("category")
    results = {}
    with torch_threads(args.threads):
        for m in methods:
            results[m] = {"metrics": record_metrics(records[m]),
                          "top1": failure_breakdown(records[m]),
                          "fps": method_fps(networks, m, image, first["texts"][0], category,
                                            iters=args.fps_iters)}
    table = methods_table(results)
    settings = (networks.models["cgnet"].settings.to_dict() if "cgnet" in networks.models
                else None)
    result = {"methods": results, "paper": {m: dict(zip([*TABLE_COLUMNS, "fps"], v, strict=True))
                                            for m, v in PAPER_TABLE.items()},
              "cgnet_settings": settings,
        "checkpoints": {"cgnet": str(args.checkpoint or DEFAULT_WEIGHTS),
                        "agnostic": str(args.agnostic or AGNOSTIC_WEIGHTS),
                        "retrieval": str(args.retrieval or RETRIEVAL_WEIGHTS)},
        "data": str(args.data), "split": args.split, "threads": args.threads}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    (args.markdown or args.json.with_suffix(".md")).write_text(table)
    save_methods_chart(results, args.json.with_suffix(".png"))
    print(table)
    return 0


def save_sample_images(records: list[dict], out_dir: Path, n: int, top_k: int = 5) -> list[Path]:
    """Annotated PNGs of the top-k grasps (best in red) over the ground truth (grey) for the
    first ``n`` records with a target and the first no-target one (records with images)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with_image = [r for r in records if r["image"] is not None]
    chosen = [r for r in with_image if r["target"] >= 0][:n]
    chosen += [r for r in with_image if r["target"] < 0][:1]
    paths = []
    for i, r in enumerate(chosen):
        img = r["image"].permute(1, 2, 0).numpy()
        img = draw_grasps(img, list(r["gt"]), color=(170, 170, 170))
        img = draw_grasps(img, list(r["pred"][:top_k, :5]), color=(0, 220, 0), highlight=0)
        canvas = cv2.copyMakeBorder(img, 0, 22, 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))
        note = f"{r['text']}  ({len(r['pred'])} out)"
        cv2.putText(canvas, note[:60], (3, canvas.shape[0] - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1, cv2.LINE_AA)
        path = out_dir / f"{i:02d}_{r['scene_id']}.png"
        cv2.imwrite(str(path), cv2.cvtColor(canvas, cv2.COLOR_RGB2BGR))
        paths.append(path)
    return paths


PLACEMENTS = ("on_top", "covered", "under_other", "apart", "no_target")


def target_placement(scene: dict, sample: dict) -> str:
    """Where a sample's target lies in its scene record (``PLACEMENTS``): ``on_top`` /
    ``covered`` (the object an on-top / covered scene stacked on another / laid another
    partly over), ``under_other`` (another object with one resting on it), ``apart`` (the
    rest, also in scenes without arrangement fields) or ``no_target``."""
    t = sample["target"]
    if t < 0:
        return "no_target"
    arrangement = scene.get("arrangement")
    if arrangement in STACKED and t == scene.get("arrangement_target"):
        return arrangement
    objects = scene.get("objects", [])
    return "under_other" if t < len(objects) and objects[t].get("under") else "apart"


def scene_placements(scenes: Iterable[dict]) -> dict[str, list[str]]:
    """scene_id -> the ``target_placement`` of each of its commands, for dataset scene
    records (``CommandGraspDataset.records``)."""
    return {r["scene_id"]: [target_placement(r, smp) for smp in r["samples"]] for r in scenes}


def per_placement(records: Sequence[dict], placed: dict[str, list[str]]) -> dict[str, dict]:
    """``cgnet.metrics`` R@1 and P@1 plus the ``no_output`` share of the have-target
    records grouped by where their target lies (``placed``: scene_id -> the
    ``target_placement`` of each command), and the no-target success of the no-target
    ones. Groups in ``PLACEMENTS`` order, empty ones left out."""
    groups = group_by_command(records, placed)
    out = {}
    for name in PLACEMENTS:
        if name not in groups:
            continue
        m = record_metrics(groups[name])
        if name == "no_target":
            out[name] = {"n": len(groups[name]), "no_target_success": m["no_target_success"]}
            continue
        no_output = sum(len(r["pred"]) == 0 for r in groups[name]) / len(groups[name])
        out[name] = {"n": len(groups[name]), "R@1": m["R@1"], "P@1": m["P@1"],
                     "no_output": no_output}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, default=None,
                   help=f"model checkpoint (default: the shipped {DEFAULT_WEIGHTS.name})")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR,
                   help=f"dataset directory (default {DEFAULT_DATA_DIR})")
    p.add_argument("--split", default="test")
    p.add_argument("--json", type=Path, required=True, help="metrics JSON to write")
    p.add_argument("--markdown", type=Path, default=None, help="table (default: JSON's .md)")
    p.add_argument("--images", type=Path, default=None,
                   help="annotated top-k images (default: JSON's dir / eval_images)")
    p.add_argument("--n-images", type=int, default=8)
    p.add_argument("--top-k", type=int, default=5, help="grasps drawn per image")
    p.add_argument("--max-samples", type=int, default=None)
    p.add_argument("--threads", type=int, default=2, help="torch threads (FPS and the run)")
    p.add_argument("--fps-iters", type=int, default=20)
    p.add_argument("--box-score", choices=SCORES, default=None,
                   help="what ranks the kept grasps (default: the checkpoint's setting; "
                        "'orientation' = the paper)")
    p.add_argument("--table", action="store_true",
                   help="the paper's Table I: every --methods method on the same split "
                        "(cgnet.baselines), FPS back to back")
    p.add_argument("--methods", default="all",
                   help="with --table: comma-separated of cgnet, agn-rnd, ret-gr, cg+ret, "
                        "obj-gr (default all)")
    p.add_argument("--agnostic", type=Path, default=None,
                   help=f"the task-agnostic grasp network (default {AGNOSTIC_WEIGHTS.name})")
    p.add_argument("--retrieval", type=Path, default=None,
                   help=f"the object retrieval network (default {RETRIEVAL_WEIGHTS.name})")
    add_inference_options(p)
    args = p.parse_args(argv)
    try:
        check_inference_options(args)
    except SettingsError as e:
        print(f"cgnet.evaluate: {e}", file=sys.stderr)
        return 2
    if args.table:
        return table_main(args)
    from cgnet.data.dataset import CommandGraspDataset
    from cgnet.data.records import DataError

    torch.set_num_threads(args.threads)
    try:
        ckpt = load_checkpoint(args.checkpoint or DEFAULT_WEIGHTS)
        check_cgnet(ckpt.model, args.checkpoint or DEFAULT_WEIGHTS)
        data = CommandGraspDataset(args.data, args.split, vocab=ckpt.vocab, augment=False)
    except (CheckpointError, DataError) as e:
        print(f"cgnet.evaluate: {e}", file=sys.stderr)
        return 2
    if len(data) == 0:
        print(f"cgnet.evaluate: no {args.split} scenes in {args.data}", file=sys.stderr)
        return 2
    model = ckpt.model
    if not apply_options(model, args):
        return 2
    records = predict_scenes(model, (data[i] for i in range(len(data))), args.max_samples,
                             keep_images=args.n_images)
    metrics = record_metrics(records)
    first = data[0]
    fps = measure_fps(model, ckpt.vocab, first["image"].permute(1, 2, 0).numpy(),
                      first["texts"][0], iters=args.fps_iters, threads=args.threads)
    images = save_sample_images(records, args.images or args.json.parent / "eval_images",
                                args.n_images, args.top_k)
    label = f"this ({model.config.backbone}, sim, CPU {args.threads} threads)"
    table = markdown_table(metrics, fps["fps"], label)
    named = {r["scene_id"]: [smp["category"] for smp in r["samples"]]
             for r in data.records if all("category" in smp for smp in r["samples"])}
    categories = per_category(records, named)
    placements = per_placement(records, scene_placements(data.records))
    result = {"metrics": metrics, "top1": failure_breakdown(records),
              "per_category": categories, "per_placement": placements, "fps": fps,
              "paper": PAPER,
              "checkpoint": str(args.checkpoint or DEFAULT_WEIGHTS), "data": str(args.data),
              "split": args.split, "config": model.config.to_dict(),
              "images": [str(x) for x in images]}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    (args.markdown or args.json.with_suffix(".md")).write_text(table)
    print(table)
    print("top-1 of the have-target samples: " + ", ".join(
        f"{k} {100 * v:.1f}%" for k, v in result["top1"].items()))
    ranked = sorted((v["correct"], k) for k, v in categories.items() if v["correct"] is not None)
    if ranked:
        print("top-1 correct per category, worst first: " + ", ".join(
            f"{k} {100 * v:.0f}%" for v, k in ranked))
    print("by where the target lies: " + ", ".join(
        f"{k} (n={v['n']}) " + (f"no-target {100 * v['no_target_success']:.1f}%"
                                if k == "no_target" else
                                f"R@1 {100 * v['R@1']:.1f}, no output {100 * v['no_output']:.1f}%")
        for k, v in placements.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
