"""Work that outgrows one machine: trials and scenes as Ray tasks.

``demo.trials --ray [ADDRESS]`` and ``cgnet.data.generate --ray [ADDRESS]`` hand their
units of work (a trial, a scene) to Ray: ``ray.init(address)``, a local Ray when no
address is given. Ray is an optional extra (``pip install -e '.[ray]'``); without it the
option says how to get it. The workers need not share a file system with the driver:
each unit returns its record and the bytes of the files it made, and the driver writes
them where a local run would, so the records and files are the same as a local run's for
the same seeds; the driver's journal still decides what a resumed batch skips. On a
local Ray the workers import the repository where it is; a cluster's workers get a copy
of it from Ray (``runtime_env`` ``working_dir``, without ``UPLOAD_EXCLUDES``), and each
node needs the project's Python packages installed (``pip install -e '.[ray]'``).

Ray rather than hand-written sockets: it schedules over a cluster's nodes, restarts
nothing silently, and reports a remote exception with its traceback.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

LOCAL = "local"  # ``--ray`` with no address: start a local Ray
ROOT = Path(__file__).resolve().parents[1]  # the repository
# what a cluster's workers are not sent of the repository (environments, data, outputs)
UPLOAD_EXCLUDES = [".git", ".venv", "data", "out", "runs", "*.egg-info", "__pycache__"]


def remote_path(path: Path, address: str | None) -> Path:
    """``path`` as a Ray worker must open it: absolute on a local Ray; on a cluster,
    relative to the repository when it lies in it (the workers run in its uploaded copy),
    else absolute (then it must be there on every node)."""
    full = path.resolve()
    if address not in (None, LOCAL):
        try:
            return full.relative_to(ROOT)
        except ValueError:
            pass
    return full


class ClusterError(RuntimeError):
    """Ray is missing or cannot be reached (the message says what to do)."""


def start_ray(address: str | None) -> Any:
    """The ``ray`` module, initialised against ``address`` (None or ``"local"``: a local
    Ray of this machine's CPUs; else a running cluster's address, e.g. ``ray://host:10001``
    or ``auto``)."""
    try:
        import ray
    except ImportError as e:
        raise ClusterError("--ray needs Ray: pip install -e '.[ray]' (or pip install ray)"
                           ) from e
    if ray.is_initialized():
        return ray
    kwargs: dict[str, Any] = {"log_to_driver": False, "include_dashboard": False,
                              "configure_logging": False}
    try:
        if address in (None, LOCAL):
            # the workers import this repository's packages from where it is
            env = {"PYTHONPATH": os.pathsep.join(
                p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
            ray.init(num_cpus=os.cpu_count(), runtime_env={"env_vars": env}, **kwargs)
        else:
            # a cluster's nodes get the repository's code (and shipped weights) from Ray
            ray.init(address=address, runtime_env={"working_dir": str(ROOT),
                                                   "excludes": UPLOAD_EXCLUDES}, **kwargs)
    except Exception as e:  # noqa: BLE001 - ConnectionError, RuntimeError, ValueError...
        where = "a local Ray" if address in (None, LOCAL) else f"Ray at {address}"
        raise ClusterError(f"could not start {where}: {type(e).__name__}: {e}") from e
    return ray


def write_files(root: Path, files: dict[str, bytes]) -> None:
    """Write what a unit of work returned (path relative to ``root`` -> bytes), each
    file whole (``cgnet.data.records.write_atomic``), its directory made if missing."""
    from cgnet.data.records import write_atomic

    for rel, data in files.items():
        path = Path(root) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, data)


def cluster_cpus(ray: Any) -> int:
    """CPUs the Ray cluster has (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def map_tasks(ray: Any, fn: Callable[[Any], Any], items: Iterable[Any],
              in_flight: int | None = None) -> Iterator[tuple[Any, Any, BaseException | None]]:
    """``fn`` on each item as a Ray task, in completion order: ``(item, result, None)``,
    or ``(item, None, error)`` for a task that raised or whose worker died. At most
    ``in_flight`` tasks (default: twice the cluster's CPUs) are submitted at once, so a
    stop loses little. The tasks still running when the caller stops are cancelled."""
    remote = ray.remote(num_cpus=1, max_retries=0)(fn)
    todo = list(items)
    limit = in_flight or 2 * cluster_cpus(ray)
    running: dict[Any, Any] = {}
    try:
        while todo or running:
            while todo and len(running) < limit:
                item = todo.pop(0)
                running[remote.remote(item)] = item
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                item = running.pop(ref)
                try:
                    yield item, ray.get(ref), None
                except Exception as e:  # noqa: BLE001 - RayTaskError, WorkerCrashedError
                    yield item, None, e
    finally:
        for ref in running:
            ray.cancel(ref, force=True)


def map_actors(ray: Any, make: Callable[[], Any], method: str, items: Iterable[Any],
               actors: int) -> Iterator[tuple[Any, Any, BaseException | None]]:
    """Like ``map_tasks`` on ``actors`` long-lived workers: each is ``make()`` once (a
    loaded network, say) and runs ``getattr(worker, method)(item)`` for item after item.
    A worker that dies is replaced; its item comes back with the error."""

    class Worker:
        def __init__(self) -> None:
            self.impl = make()

        def run(self, item: Any) -> Any:
            return getattr(self.impl, method)(item)

    cls = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(Worker)
    todo = list(items)
    pool = [cls.remote() for _ in range(max(1, min(actors, len(todo))))]
    idle = list(pool)
    running: dict[Any, tuple[Any, Any]] = {}
    try:
        while todo or running:
            while todo and idle:
                actor, item = idle.pop(), todo.pop(0)
                running[actor.run.remote(item)] = (actor, item)
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                actor, item = running.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayActorError as e:  # the worker died: a new one
                    idle.append(cls.remote())
                    yield item, None, e
                    continue
                except Exception as e:  # noqa: BLE001 - the method raised
                    idle.append(actor)
                    yield item, None, e
                    continue
                idle.append(actor)
                yield item, result, None
    finally:
        for actor in pool + idle:
            ray.kill(actor)
