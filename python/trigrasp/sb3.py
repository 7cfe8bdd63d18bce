"""Stable-Baselines3 ``VecEnv`` over the native batch (no subprocesses).

SB3's conventions: a finished environment resets within the same step, its last observation
goes to ``infos[i]["terminal_observation"]``, and a time-limit end is flagged with
``infos[i]["TimeLimit.truncated"]``. The native batch runs in its "same_step" autoreset mode,
so the reset happens in native code too. At an episode's end ``infos[i]["episode"]`` holds
its return, length and end time the way SB3's ``Monitor`` wrapper writes them, so SB3 logs
``rollout/ep_rew_mean`` and ``rollout/ep_len_mean`` (bookkeeping of the native rewards only).
Importing this module imports SB3 (and torch).
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from trigrasp._native import GraspBatch
from trigrasp.env import _actions, _check_reset_options, _names, _non_negative, _spaces

#: What a step returns: observations [N, D], rewards [N], dones [N] and one info per environment.
StepReturn = tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]


class GraspSB3VecEnv(VecEnv):
    """N native grasping environments as an SB3 ``VecEnv``.

    Args:
        num_envs: number of environments; environment i is seeded ``seed + i``.
        config: task configuration (nested dict, keys of the native ``TaskConfig``).
        threads: worker threads of the native batch (0: every core).
        seed: seed of the first reset.

    """

    def __init__(
        self,
        num_envs: int = 1,
        config: dict[str, Any] | None = None,
        threads: int = 0,
        seed: int = 0,
    ) -> None:
        _non_negative(num_envs=num_envs, threads=threads, seed=seed)
        self._batch = GraspBatch(json.dumps(config or {}), num_envs, seed, "same_step", threads)
        observation_space, action_space = _spaces(self._batch)
        # Before the base class asks for it.
        self.render_mode = None
        super().__init__(num_envs, observation_space, action_space)
        self._pending: np.ndarray | None = None
        self._next_seed: int | None = seed
        # Per-environment episode bookkeeping (Monitor's "episode" info).
        self._t_start = time.time()
        self._ep_return = np.zeros(num_envs, dtype=np.float64)
        self._ep_length = np.zeros(num_envs, dtype=np.int64)
        # False for an episode restored mid-way: its return before the restore is unknown,
        # so its end reports no "episode" info.
        self._ep_whole = np.ones(num_envs, dtype=bool)

    @property
    def object_names(self) -> list[str]:
        """Object names by the ``object`` info index."""
        return self._batch.object_names

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seeds the next reset: environment i gets ``seed + i``."""
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Resets every environment; the reset infos go to ``self.reset_infos``.

        Options set with ``set_options`` must be empty: the task takes none (see
        :data:`trigrasp.env.RESET_OPTIONS`).
        """
        for options in getattr(self, "_options", []):
            _check_reset_options(options)
        seed = self._next_seed
        if self._seeds and self._seeds[0] is not None:
            seed = self._seeds[0]
        obs, infos = self._batch.reset(seed)
        self._next_seed = None
        self._reset_seeds()
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self._ep_whole[:] = True
        self.reset_infos = _rows(_names(self._batch, infos), self.num_envs)
        return obs

    def snapshot(self) -> str:
        """Every environment's state as JSON (random stream, episode seed, actions so far).

        :meth:`restore` rebuilds it exactly; training checkpoints store it so that a resumed
        run continues the episodes that were in flight.
        """
        return self._batch.snapshot()

    def restore(self, snapshot: str) -> np.ndarray:
        """Restores a :meth:`snapshot`; returns the current observations [N, D].

        An episode restored mid-way ends without an ``"episode"`` info: the rewards it
        collected before the snapshot are not part of it.
        """
        obs = self._batch.restore(snapshot)
        self._next_seed = None
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        envs = json.loads(snapshot).get("envs", [])
        for i in range(self.num_envs):
            episode = envs[i].get("episode") if i < len(envs) else None
            steps = int(episode.get("steps", 0)) if episode else 0
            self._ep_whole[i] = not (episode and steps > 0 and not episode.get("done"))
        return obs

    def step(self, actions: np.ndarray) -> StepReturn:
        """Steps every environment with ``actions`` [N, 4] (step_async, then step_wait)."""
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions: np.ndarray) -> None:
        """Stores the actions for :meth:`step_wait`."""
        self._pending = _actions(actions, (self.num_envs, self._batch.action_dim))

    def step_wait(self) -> StepReturn:
        """Steps the batch with the stored actions."""
        if self._pending is None:
            raise RuntimeError("step_async must be called before step_wait")
        obs, rewards, terminated, truncated, infos = self._batch.step(self._pending)
        self._pending = None
        rows = _rows(_names(self._batch, infos), self.num_envs)
        dones = terminated | truncated
        final = infos.get("final_observation")
        self._ep_return += rewards
        self._ep_length += 1
        for i, row in enumerate(rows):
            row["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            row["is_success"] = bool(row["success"])
            if dones[i] and final is not None:
                row["terminal_observation"] = final[i]
            if dones[i]:
                if self._ep_whole[i]:
                    row["episode"] = {
                        "r": float(self._ep_return[i]),
                        "l": int(self._ep_length[i]),
                        "t": round(time.time() - self._t_start, 6),
                    }
                self._ep_return[i] = 0.0
                self._ep_length[i] = 0
                self._ep_whole[i] = True
        return obs, rewards.astype(np.float32), dones, rows

    def close(self) -> None:
        """Releases the native environments and worker threads now; idempotent."""
        self._batch.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the (shared) environment, once per index."""
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets an attribute on the adapter (the environments share their settings)."""
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Calls a method of the adapter once per index."""
        method = getattr(self, method_name)
        return [method(*method_args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The native environments carry no Gymnasium wrappers."""
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices


def _rows(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """A Gymnasium vector info dict as SB3's list of per-environment dicts."""
    rows: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_") or key == "final_observation":
            continue
        for i in range(n):
            item = value[i]
            rows[i][key] = item.item() if isinstance(item, np.generic) else item
    return rows
