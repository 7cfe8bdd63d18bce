"""Gymnasium interfaces of the native grasping task.

- :class:`GraspEnv`: one environment (``gymnasium.make("trigrasp/Grasp-v0")``);
- :class:`GraspVectorEnv`: the native batch as a Gymnasium 1.x ``VectorEnv`` with next-step
  autoreset (``gymnasium.make_vec("trigrasp/Grasp-v0", num_envs=N,
  vectorization_mode="vector_entry_point")``).

Both hold no task logic: reset, step, reward and termination run in ``grasp-core``; this
module only translates the calling conventions. Configuration keys are those of the native
``TaskConfig`` (see ``trigrasp.env.default_config()``), given as a nested dict.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from trigrasp._native import GraspBatch, InvalidInputError, TaskEnvironments

ENV_ID = "trigrasp/Grasp-v0"

#: Keys ``reset(options=...)`` accepts: none, the task takes every setting from its
#: configuration (the object set, the scene), so an option could only be ignored.
RESET_OPTIONS: tuple[str, ...] = ()


def default_config() -> dict[str, Any]:
    """The task configuration with every default filled in."""
    return GraspBatch("{}", 1, 0).config


def _spaces(batch: TaskEnvironments) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    low, high = batch.observation_bounds()
    observation = gym.spaces.Box(low=low, high=high, dtype=np.float32)
    action = gym.spaces.Box(low=-1.0, high=1.0, shape=(batch.action_dim,), dtype=np.float32)
    return observation, action


def _non_negative(**values: int) -> None:
    """Refuses a negative count or seed by name (the native layer takes unsigned integers)."""
    for name, value in values.items():
        if value < 0:
            raise InvalidInputError(f"invalid input: {name} = {value}; expected an integer >= 0")


def _check_reset_options(options: Any) -> None:
    """Refuses reset options other than :data:`RESET_OPTIONS`, naming the key."""
    if options is None:
        return
    if not isinstance(options, Mapping):
        raise InvalidInputError(
            f"invalid input: reset options = {options!r}; expected a dict or None"
        )
    for key in options:
        if key not in RESET_OPTIONS:
            allowed = ", ".join(map(repr, RESET_OPTIONS)) or "none (reset takes no options)"
            raise InvalidInputError(f"invalid input: reset option {key!r}; allowed: {allowed}")


def _actions(actions: Any, shape: tuple[int, int]) -> np.ndarray:
    """Actions as a C-contiguous float32 array of ``shape``; a clear error otherwise."""
    array = np.asarray(actions)
    if array.dtype.kind not in "fiu":
        raise InvalidInputError(
            f"invalid input: actions.dtype = {array.dtype}; expected a real number type"
        )
    array = np.ascontiguousarray(array, dtype=np.float32)
    if array.shape != shape:
        raise InvalidInputError(f"invalid input: actions.shape = {array.shape}; expected {shape}")
    return array


def _names(batch: TaskEnvironments, infos: dict[str, Any]) -> dict[str, Any]:
    """Adds readable failure and object names to an info dict of arrays."""
    failures = batch.failure_names()
    objects = batch.object_names
    infos["failure"] = np.array([failures[c] for c in infos["failure_code"]], dtype=object)
    infos["object_name"] = np.array([objects[i] for i in infos["object"]], dtype=object)
    infos["fault"] = np.array(infos["fault"], dtype=object)
    infos["perception"] = np.array(infos["perception"], dtype=object)
    return infos


class GraspEnv(gym.Env[np.ndarray, np.ndarray]):
    """One grasping environment (a native batch of one).

    Args:
        config: task configuration (nested dict, keys of the native ``TaskConfig``).
        render_mode: unused (no renderer yet); accepted for Gymnasium compatibility.
        seed: the seed of the first reset when it is given none (None: a random one, as
            Gymnasium does).

    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
        seed: int | None = None,
    ) -> None:
        if seed is not None:
            _non_negative(seed=seed)
        self._batch = GraspBatch(json.dumps(config or {}), 1, 0, "next_step")
        self.observation_space, self.action_space = _spaces(self._batch)
        self.render_mode = render_mode
        self._needs_reset = True
        self._seeded = False
        self._first_seed = seed

    @property
    def object_names(self) -> list[str]:
        """Object names by the ``object`` info index."""
        return self._batch.object_names

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode; ``seed`` re-seeds the environment's random stream.

        ``options`` must be empty: the task takes no reset options (see
        :data:`RESET_OPTIONS`), and an unknown key is refused rather than ignored.
        """
        _check_reset_options(options)
        if seed is None and not self._seeded:
            seed = self._first_seed
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            # Gymnasium's convention: an unseeded first reset draws a random seed.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        obs, infos = self._batch.reset(seed)
        self._needs_reset = False
        return obs[0], _single(_names(self._batch, infos))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Moves the gripper by ``action``; see the native task for the semantics."""
        if self._needs_reset and not self._batch.closed:
            raise gym.error.ResetNeeded("call reset() before step() (and after an episode ends)")
        actions = _actions(np.asarray(action).reshape(1, -1), (1, self._batch.action_dim))
        obs, rewards, terminated, truncated, infos = self._batch.step(actions)
        self._needs_reset = bool(terminated[0] or truncated[0])
        info = _single(_names(self._batch, infos))
        return obs[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), info

    def close(self) -> None:
        """Releases the native environment now; later calls but ``close`` raise."""
        self._batch.close()


def _single(infos: dict[str, Any]) -> dict[str, Any]:
    """The first environment's entries of a vector info dict, as Python scalars."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_") or key in ("final_observation", "reset"):
            continue
        item = value[0]
        out[key] = item.item() if isinstance(item, np.generic) else item
    return out


class GraspVectorEnv(VectorEnv):
    """The native batch as a Gymnasium ``VectorEnv`` (next-step autoreset).

    Args:
        num_envs: number of environments; environment i is seeded ``seed + i``.
        config: task configuration (nested dict).
        threads: worker threads of the native batch (0: every core).
        seed: default seed of the first reset when ``reset`` gets none.

    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        config: dict[str, Any] | None = None,
        threads: int = 0,
        seed: int = 0,
        render_mode: str | None = None,
    ) -> None:
        _non_negative(num_envs=num_envs, threads=threads, seed=seed)
        self._batch = GraspBatch(json.dumps(config or {}), num_envs, seed, "next_step", threads)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self._batch)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._first_seed: int | None = seed

    @property
    def object_names(self) -> list[str]:
        """Object names by the ``object`` info index."""
        return self._batch.object_names

    @property
    def config(self) -> dict[str, Any]:
        """The resolved task configuration."""
        return self._batch.config

    def record(self, directory: str | None, every: int = 1) -> None:
        """Records every ``every``-th episode of each environment to ``directory`` (MCAP)."""
        self._batch.record(directory, every)

    def last_step_seconds(self) -> np.ndarray:
        """Wall time of each environment's part of the last step, s (float64, shape [N]).

        Includes the reset where the step reset the environment; zeros before the first step.
        """
        return np.asarray(self._batch.last_step_seconds())

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every environment (environment i seeded ``seed + i``).

        ``options`` must be empty (see :data:`RESET_OPTIONS`).
        """
        _check_reset_options(options)
        if isinstance(seed, list):
            if len(seed) != self.num_envs or any(s != seed[0] + i for i, s in enumerate(seed)):
                raise InvalidInputError(
                    "invalid input: seed list must be [s, s + 1, ..., s + num_envs - 1]"
                )
            seed = seed[0]
        if seed is None and self._first_seed is not None:
            seed, self._first_seed = self._first_seed, None
        obs, infos = self._batch.reset(seed)
        return obs, _names(self._batch, infos)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Steps every environment; finished ones reset on their next step."""
        array = _actions(actions, (self.num_envs, self._batch.action_dim))
        obs, rewards, terminated, truncated, infos = self._batch.step(array)
        return obs, rewards, terminated, truncated, _names(self._batch, infos)

    def close_extras(self, **kwargs: Any) -> None:
        """Releases the native environments and worker threads (``close()`` calls it once)."""
        self._batch.close()


def register() -> None:
    """Registers ``trigrasp/Grasp-v0`` with Gymnasium (idempotent)."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="trigrasp.env:GraspEnv",
        vector_entry_point="trigrasp.env:GraspVectorEnv",
    )
