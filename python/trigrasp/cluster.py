"""Ray, local by default: the session of a command, and evaluations shared out to workers.

Needs the ``cluster`` extra (``pip install 'trigrasp[cluster]'``: Ray with Tune, Optuna);
nothing else in the package imports Ray, and this module imports it only when a session
starts, so ``import trigrasp.cluster`` works without it.

:func:`ray_session` joins the cluster at ``--address`` (or ``RAY_ADDRESS``); with neither it
starts Ray on this machine for the command - CPUs bounded, no dashboard, quiet, bound to the
loopback interface - and stops it at the end. :func:`evaluate_on_workers` runs the episodes of
an evaluation as Ray tasks, each a subset of the episode indices run by the native core with
the whole evaluation's seeds, so the records put back in order are those of a local run, bit
for bit.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from trigrasp import _native
from trigrasp._progress import ProgressCallback
from trigrasp.config import to_json

#: What to tell a user whose installation lacks Ray.
INSTALL_HINT = "pip install 'trigrasp[cluster]' (Ray with Tune, and Optuna)"

#: Ray's switch of multi-machine clusters on desktops; off, a node uses the loopback address.
_LOOPBACK_ONLY = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"

#: Native threads of one evaluation task: one Ray CPU each.
_TASK_THREADS = 1

#: Tasks per worker an evaluation is cut into: small enough parts that a worker given costly
#: episodes (long grasps) does not hold up the end while the others wait.
_PARTS_PER_WORKER = 4


class ClusterExtraMissing(ImportError):
    """Ray (the ``cluster`` extra) is not installed; the message says how to install it."""


def require_ray(what: str) -> Any:
    """The ``ray`` module, or :class:`ClusterExtraMissing` naming ``what`` needs it."""
    try:
        import ray
    except ImportError as e:
        raise ClusterExtraMissing(f"{what} needs the cluster extra: {INSTALL_HINT}") from e
    return ray


def require_cluster_extra(what: str) -> None:
    """Checks that the whole cluster extra is installed (Ray Tune, Optuna, its writers)."""
    try:
        import matplotlib  # noqa: F401
        import optuna  # noqa: F401
        import tomli_w  # noqa: F401
        from ray import tune  # noqa: F401
    except ImportError as e:
        raise ClusterExtraMissing(f"{what} needs the cluster extra ({e}): {INSTALL_HINT}") from e


def cluster_address(address: str | None) -> str | None:
    """The cluster to join: ``address``, else ``RAY_ADDRESS``, else None (a local Ray)."""
    return address or os.environ.get("RAY_ADDRESS") or None


@contextlib.contextmanager
def ray_session(address: str | None, num_cpus: int, what: str) -> Iterator[Any]:
    """A Ray session for one command; yields the ``ray`` module.

    ``address`` (or ``RAY_ADDRESS``) joins that cluster, and the session only disconnects at
    the end. Without one, Ray starts on this machine with ``num_cpus`` CPUs (at most the
    machine's), no dashboard, warnings only, listening on 127.0.0.1 alone (when Ray was not
    imported before in this process) and without usage statistics, and is stopped at the
    end. A Ray already connected in this process (a caller's) is used as it is and left
    running.
    """
    target = cluster_address(address)
    if target is None:
        # Read when Ray is imported: the node's address becomes 127.0.0.1 (as Ray does on a
        # desktop), so that a Ray started here listens on the loopback interface only.
        os.environ.setdefault(_LOOPBACK_ONLY, "0")
    ray = require_ray(what)
    if ray.is_initialized():
        yield ray
        return
    common: dict[str, Any] = {
        "logging_level": logging.WARNING,
        "log_to_driver": False,
        "configure_logging": True,
    }
    # Ray reads it when the session starts: no statistics are sent from here.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    # Ray's driver installs a SIGTERM handler that exits at once; the command's own handlers
    # (stop cleanly, exit 143) are put back after it.
    handlers = (
        {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        if threading.current_thread() is threading.main_thread()
        else {}
    )
    if target is not None:
        ray.init(address=target, **common)
    else:
        ray.init(
            address="local",
            num_cpus=max(1, min(num_cpus, os.cpu_count() or 1)),
            include_dashboard=False,
            **common,
        )
    for s, handler in handlers.items():
        if handler is not None:
            signal.signal(s, handler)
    try:
        yield ray
    finally:
        ray.shutdown()


def _evaluate_part(
    policy: str,
    weights: bytes | None,
    config_json: str,
    episodes: int,
    seed: int,
    indices: list[int],
) -> list[Any]:
    """One Ray task: the records of the episodes at ``indices`` (the native core's seeds).

    ``weights`` are the bytes of the policy file, carried to the worker (its machine may not
    have the file); None for the scripted planner.
    """
    # Read by the native thread pool when it first starts in this worker process: one
    # thread per Ray CPU, so that tasks side by side do not oversubscribe the cores.
    os.environ.setdefault("RAYON_NUM_THREADS", str(_TASK_THREADS))
    if weights is None:
        return _native.evaluate_scripted(config_json, episodes, seed, None, indices)
    with tempfile.TemporaryDirectory(prefix="trigrasp-policy-") as folder:
        path = Path(folder) / Path(policy).name
        path.write_bytes(weights)
        return _native.evaluate_policy(config_json, str(path), episodes, seed, None, indices)


def episode_count(config: dict[str, Any] | None, episodes: int) -> int:
    """Episodes of an evaluation of ``config``: object slots times ``episodes``."""
    batch = _native.GraspBatch(to_json(config), 1, 0)
    try:
        return len(batch.object_names) * episodes
    finally:
        batch.close()


def split(total: int, parts: int) -> list[list[int]]:
    """``range(total)`` dealt out to ``parts`` lists in turn (episode i to part i mod parts).

    Dealt rather than cut in runs: consecutive episodes are of one object and cost alike, so
    each part gets a share of every object.
    """
    parts = max(1, min(parts, total))
    return [list(range(p, total, parts)) for p in range(parts)] if total else []


def evaluate_on_workers(
    policy: str,
    config: dict[str, Any] | None,
    episodes: int,
    seed: int,
    progress: ProgressCallback | None,
    workers: int,
    ray: Any,
) -> list[dict[str, Any]]:
    """The records of evaluating ``policy`` (``"scripted"`` or a policy file) on Ray workers.

    The episodes are dealt out (:func:`split`) to tasks of one CPU each, at most ``workers``
    of them running at once; each task runs its episodes natively with the seeds of the whole
    evaluation, and the records come back in the order of a local run: equal to it bit for
    bit. ``progress(done, total)`` counts the episodes of the finished tasks. Ctrl-C cancels
    the tasks in flight and is raised.
    """
    config_json = to_json(config)
    total = episode_count(config, episodes)
    parts = split(total, workers * _PARTS_PER_WORKER)
    weights = None if policy == "scripted" else ray.put(Path(policy).read_bytes())
    task = ray.remote(num_cpus=_TASK_THREADS, max_retries=0)(_evaluate_part)
    records: list[dict[str, Any] | None] = [None] * total
    waiting = list(range(len(parts)))
    running: dict[Any, int] = {}
    done = 0
    if progress is not None:
        progress(0, total)
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                p = waiting.pop(0)
                ref = task.remote(policy, weights, config_json, episodes, seed, parts[p])
                running[ref] = p
            ready, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
            for ref in ready:
                p = running.pop(ref)
                for i, record in zip(parts[p], ray.get(ref), strict=True):
                    records[i] = record
                done += len(parts[p])
            if progress is not None:
                progress(done, total)
    except BaseException:
        for ref in running:
            ray.cancel(ref, force=True)
        raise
    return [r for r in records if r is not None]
