"""The paper's metrics over ranked grasp predictions (pure functions, numpy).

A *sample* is one (image, command) pair with its ranked predicted grasps
[K, 5+] (x, y, theta, w, h[, score]), best first, and the ground-truth grasps
[N, 5] of the object the command asks for; N = 0 marks a no-target sample (the
named object is absent). A predicted grasp is correct when
``objects.grasps.is_correct`` holds for it against some ground-truth grasp
(rotated IoU > 0.25 and angle difference < 30 deg).

- R@k: share of the have-target samples with at least one correct grasp among
  their top k. A sample with no output counts as a miss.
- P@k: share of correct grasps among the top-k grasps output, pooled over the
  have-target samples: sum(correct in top k) / sum(min(k, K)). As in the
  paper it counts over the grasps output, so a sample with fewer than k
  outputs adds only what it output, and one with no output adds nothing (it is
  counted in R@k instead). 0 when nothing was output at all.
- No-target success: share of the no-target samples with no grasp output.

Every figure is a fraction in [0, 1]; ``None`` where there is no sample to
count (no have-target or no no-target samples).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from objects.grasps import is_correct

KS = (1, 3, 5, 10)


def correct_flags(predictions: np.ndarray, targets: np.ndarray, k: int) -> list[bool]:
    """Correctness of each of the top ``k`` predictions [K, 5+] against targets [N, 5]."""
    preds = np.asarray(predictions, float)
    if preds.size == 0:
        return []
    gts = np.asarray(targets, float).reshape(-1, 5)
    return [is_correct(p[:5], gts) for p in preds.reshape(preds.shape[0], -1)[:k]]


def recall_at_k(flags: Sequence[Sequence[bool]], k: int) -> float | None:
    """R@k of have-target samples given each one's correctness flags (ranked)."""
    if not flags:
        return None
    return float(np.mean([any(f[:k]) for f in flags]))


def precision_at_k(flags: Sequence[Sequence[bool]], k: int) -> float | None:
    """P@k pooled over the grasps output (see the module docstring)."""
    if not flags:
        return None
    output = sum(len(f[:k]) for f in flags)
    return float(sum(sum(f[:k]) for f in flags) / output) if output else 0.0


def no_target_success(output_counts: Sequence[int]) -> float | None:
    """Share of no-target samples with no grasp output, from their output counts."""
    if not len(output_counts):
        return None
    return float(np.mean([n == 0 for n in output_counts]))


def grasp_metrics(predictions: Sequence[np.ndarray], targets: Sequence[np.ndarray],
                  ks: Sequence[int] = KS) -> dict[str, float | int | None]:
    """R@k, P@k for ``ks``, no-target success and sample counts.

    ``predictions[i]`` [K_i, 5+] ranked grasps of sample i; ``targets[i]`` [N_i, 5] its
    target's ground-truth grasps (N_i = 0: a no-target sample)."""
    if len(predictions) != len(targets):
        raise ValueError(f"{len(predictions)} predictions for {len(targets)} samples")
    kmax = max(ks)
    flags, empty_counts = [], []
    for pred, gt in zip(predictions, targets, strict=True):
        n_out = int(np.shape(pred)[0]) if np.size(pred) else 0
        if np.size(gt) == 0:
            empty_counts.append(n_out)
        else:
            flags.append(correct_flags(pred, gt, kmax))
    out: dict[str, float | int | None] = {}
    for k in ks:
        out[f"R@{k}"] = recall_at_k(flags, k)
    for k in ks:
        out[f"P@{k}"] = precision_at_k(flags, k)
    out["no_target_success"] = no_target_success(empty_counts)
    out["n_samples"] = len(predictions)
    out["n_target"] = len(flags)
    out["n_no_target"] = len(empty_counts)
    return out


def frames_per_second(call: Callable[[], object], iters: int = 20, warmup: int = 3
                      ) -> dict[str, float]:
    """How fast ``call`` (one frame's whole prediction) runs: after ``warmup`` calls,
    1 / the median of ``iters`` timed calls, with the median and fastest times [s]."""
    return interleaved_frames_per_second({"call": call}, iters, warmup)["call"]


def interleaved_frames_per_second(calls: Mapping[str, Callable[[], object]], iters: int = 20,
                                  warmup: int = 3) -> dict[str, dict[str, float]]:
    """``frames_per_second`` of each of ``calls``, timed one call of each in turn, so that
    a noisy machine's slow spells fall on all of them alike."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    for r in range(warmup + iters):
        for name, call in calls.items():
            t0 = time.perf_counter()
            call()
            if r >= warmup:
                times[name].append(time.perf_counter() - t0)
    out = {}
    for name, t in times.items():
        med = float(np.median(t))
        out[name] = {"fps": 1.0 / med, "median_s": med, "min_s": min(t), "iters": iters}
    return out
