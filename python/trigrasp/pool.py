"""An asynchronous pool of grasping environments (EnvPool's ``send`` / ``recv`` model).

:class:`~trigrasp.env.GraspVectorEnv` steps every environment together, so a batch step
lasts as long as its costliest environment: one grasp routine (close, lift and hold, thousands
of physics steps in one agent step) leaves the other cores idle. :class:`GraspEnvPool` lets
every environment advance on its own: ``send`` queues actions for some environments, native
worker threads step them, and ``recv`` returns the first ``batch_size`` to finish while the
others keep running. An off-policy learner or a data collector acts on whichever environments
are ready::

    pool = GraspEnvPool(num_envs=64, batch_size=32)
    pool.async_reset(seed=0)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = pool.recv()
        pool.send(policy(obs), info["env_id"])

Environment ``i`` is seeded ``seed + i`` and follows exactly the trajectory it would in a
``GraspVectorEnv`` given the same actions; only which environments a ``recv`` returns depends
on timing. Autoreset is Gymnasium's next-step mode: the action sent after an episode ended is
ignored and the row comes back reset (``info["reset"]``) with reward 0. After an error the
pool refuses ``send`` and ``recv`` until ``async_reset``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from trigrasp._native import GraspPool, InvalidInputError
from trigrasp.env import _actions, _names, _non_negative, _spaces


class GraspEnvPool:
    """Native grasping environments stepped asynchronously (see the module docs).

    Args:
        num_envs: number of environments; environment i is seeded ``seed + i``.
        batch_size: rows per ``recv`` (default: ``num_envs``, which makes ``step`` synchronous).
        config: task configuration (nested dict, the keys of ``trigrasp.env.default_config()``).
        seed: seed of the environments' random streams.
        threads: native worker threads (0: one per core).

    """

    def __init__(
        self,
        num_envs: int = 1,
        batch_size: int | None = None,
        config: dict[str, Any] | None = None,
        seed: int = 0,
        threads: int = 0,
    ) -> None:
        if batch_size is not None and batch_size < 1:
            raise InvalidInputError(
                f"invalid input: batch_size = {batch_size}; expected [1, num_envs = {num_envs}]"
            )
        _non_negative(num_envs=num_envs, seed=seed, threads=threads)
        self._pool = GraspPool(json.dumps(config or {}), num_envs, batch_size or 0, seed, threads)
        self.num_envs: int = self._pool.num_envs
        self.batch_size: int = self._pool.batch_size
        self.threads: int = self._pool.threads
        self.single_observation_space, self.single_action_space = _spaces(self._pool)

    @property
    def object_names(self) -> list[str]:
        """Object names by the ``object`` info index."""
        return self._pool.object_names

    @property
    def config(self) -> dict[str, Any]:
        """The resolved task configuration."""
        return self._pool.config

    def in_flight(self) -> int:
        """Environments sent and not yet received."""
        return self._pool.in_flight()

    def record(self, directory: str | None, every: int = 1) -> None:
        """Records every ``every``-th episode of each environment to ``directory`` (MCAP).

        Refused while environments are in flight.
        """
        self._pool.record(directory, every)

    def async_reset(self, seed: int | None = None) -> None:
        """Starts a new episode everywhere (environment i seeded ``seed + i`` when given).

        The first observations come back through :meth:`recv`.
        """
        self._pool.async_reset(seed)

    def send(self, actions: Any, env_id: Any) -> None:
        """Queues one action row per environment of ``env_id`` (each idle, at most once)."""
        ids = np.asarray(env_id)
        if ids.size == 0:
            ids = ids.reshape(0).astype(np.int64)  # an empty list parses as float64
        if ids.dtype.kind not in "iu" or ids.ndim != 1:
            raise InvalidInputError(
                f"invalid input: env_id = array of {ids.dtype} with shape {ids.shape};"
                " expected a 1-D integer array"
            )
        array = _actions(actions, (len(ids), self._pool.action_dim))
        self._pool.send(array, np.ascontiguousarray(ids, dtype=np.int64))

    def recv(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """The next ``batch_size`` environments to finish (all in flight, when fewer are).

        Returns ``(observations, rewards, terminated, truncated, info)``: arrays of
        ``batch_size`` rows, ``info`` a dict of arrays with ``env_id`` naming each row's
        environment, ``reset`` marking first observations, and ``step_seconds`` each row's
        native step time.
        """
        obs, rewards, terminated, truncated, infos = self._pool.recv()
        return obs, rewards, terminated, truncated, _names(self._pool, infos)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """``async_reset`` then ``recv``: the first ``batch_size`` first observations."""
        self.async_reset(seed)
        obs, _, _, _, info = self.recv()
        return obs, info

    def step(
        self, actions: Any, env_id: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """``send`` then ``recv``."""
        self.send(actions, env_id)
        return self.recv()

    def close(self) -> None:
        """Stops the worker threads and releases the environments now.

        Idempotent; every other call afterwards raises :class:`trigrasp.TriGraspError`.
        """
        self._pool.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._pool.closed
