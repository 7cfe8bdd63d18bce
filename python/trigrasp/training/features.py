"""The actor's and critic's input: the observation with a fixed normalisation.

The statistics come from the demonstrations and stay fixed for the whole run, so the exported
actor applies exactly the same map (``obs_mean``, ``obs_scale``, ``obs_clip`` in the ``.npz``,
see :mod:`trigrasp.training.export`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

#: Smallest standard deviation the normalisation divides by: an observation component that
#: never varied in the demonstrations is scaled by at most its inverse.
MIN_STD = 1e-3


class NormalizedFlatten(BaseFeaturesExtractor):
    """Flatten with a fixed input normalisation ``clip((x - mean) * scale, -clip, clip)``.

    Model files name this class by its import path, ``trigrasp.training.features``
    (:func:`trigrasp.training.algorithms.load_model` also reads files that name the module it
    was once defined in).
    """

    def __init__(
        self, observation_space: Any, mean: list[float], scale: list[float], clip: float = 10.0
    ) -> None:
        super().__init__(observation_space, int(np.prod(observation_space.shape)))
        self.mean: th.Tensor
        self.scale: th.Tensor
        self.register_buffer("mean", th.tensor(mean, dtype=th.float32))
        self.register_buffer("scale", th.tensor(scale, dtype=th.float32))
        self.clip = float(clip)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Normalised, clipped, flattened observations."""
        x = th.flatten(observations, start_dim=1)
        return th.clamp((x - self.mean) * self.scale, -self.clip, self.clip)


def observation_normalization(demos: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """The :class:`NormalizedFlatten` keyword arguments from the demonstrations' observations.

    Mean and inverse standard deviation of every observation component over all demonstration
    steps (the standard deviation at least :data:`MIN_STD`).
    """
    flat = demos["obs"].reshape(-1, demos["obs"].shape[-1])
    std = flat.std(axis=0)
    return {
        "mean": flat.mean(axis=0).tolist(),
        "scale": (1.0 / np.maximum(std, MIN_STD)).tolist(),
    }
