"""RLlib: the grasping task for RLlib's env runners.

:func:`register` registers the Gymnasium environment (:class:`trigrasp.env.GraspEnv`) with
Ray Tune's registry under :data:`ENV_NAME`, so that an algorithm configured with
``.environment(ENV_NAME, env_config={...})`` builds it in each of its env runners. The
``env_config`` is the task configuration (keys of the native ``TaskConfig``) plus an optional
``seed``. Each environment's random stream comes from where it runs: environment slot ``v``
of env runner ``w`` starts from the seed ``seed + 1000 w + v``, where ``w`` is the runner's
worker index and ``v`` its vector index (RLlib's ``EnvContext``), counted on by the
environments the runner builds with one context (its sub-environments). Runners therefore
never share an episode stream, and a run is repeatable. An explicit ``reset(seed=...)`` (an
algorithm's ``seed`` setting) is honoured as Gymnasium prescribes.

Needs Ray's RLlib (``pip install 'ray[rllib]'`` beside the cluster extra) and torch for
RLlib's models; this module imports Ray only in :func:`register`.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Mapping
from typing import Any

from trigrasp.env import GraspEnv

#: The name the environment is registered under.
ENV_NAME = "trigrasp-grasp"
#: Seeds between env runners: a runner's environments start ``SEED_STRIDE`` apart.
SEED_STRIDE = 1000

_made: Counter[tuple[int, int]] = Counter()
_lock = threading.Lock()


def env_seed(seed: int, worker_index: int, vector_index: int) -> int:
    """The first seed of the environment in slot ``vector_index`` of runner ``worker_index``."""
    return seed + SEED_STRIDE * worker_index + vector_index


def make_env(env_config: Mapping[str, Any]) -> GraspEnv:
    """The environment of an RLlib ``env_config`` (an ``EnvContext``, or a plain mapping).

    The task configuration is ``env_config`` less ``seed`` (and RLlib's ``num_envs``); the
    first reset's seed is :func:`env_seed` of the context's worker and vector index, the
    vector index counted on by the environments already made here with that context.
    """
    task = {k: v for k, v in dict(env_config).items() if k not in ("seed", "num_envs")}
    seed = int(dict(env_config).get("seed", 0))
    worker = int(getattr(env_config, "worker_index", 0) or 0)
    vector = int(getattr(env_config, "vector_index", 0) or 0)
    with _lock:
        slot = vector + _made[(worker, vector)]
        _made[(worker, vector)] += 1
    return GraspEnv(task, seed=env_seed(seed, worker, slot))


def register(name: str = ENV_NAME) -> str:
    """Registers the environment for RLlib under ``name`` (idempotent); returns the name.

    Raises :class:`trigrasp.cluster.ClusterExtraMissing` when Ray is not installed.
    """
    from trigrasp.cluster import require_ray

    require_ray("trigrasp.rllib.register()")
    from ray.tune.registry import register_env

    register_env(name, make_env)
    return name
