"""A trained actor as a native policy file (``.npz``): arrays only, run without torch.

The file holds ``layers.K.weight`` / ``layers.K.bias`` of each linear layer, ``activation``
(0: ReLU, 1: tanh between the layers; the output is always tanh) and, with a
:class:`~trigrasp.training.features.NormalizedFlatten` in front, ``obs_mean``, ``obs_scale``
and ``obs_clip``. ``trigrasp evaluate FILE.npz`` and :class:`trigrasp._native.NativePolicy`
run it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

from trigrasp._io import atomic_path
from trigrasp.training.features import NormalizedFlatten


def actor_arrays(model: BaseAlgorithm) -> dict[str, np.ndarray]:
    """The deterministic actor of ``model`` as the native ``.npz`` arrays."""
    if isinstance(model, SAC):
        modules = [*model.actor.latent_pi, model.actor.mu]
        hidden = list(model.actor.latent_pi)
        fe = model.actor.features_extractor
    elif isinstance(model, TD3):
        modules = list(model.actor.mu)
        hidden = modules[:-1]
        fe = model.actor.features_extractor
    else:
        raise TypeError(f"{type(model).__name__}: only TD3, DDPG and SAC actors export")
    linears = [m for m in modules if isinstance(m, nn.Linear)]
    others = {type(m).__name__ for m in modules if not isinstance(m, nn.Linear)}
    if not others <= {"ReLU", "Tanh"}:
        raise ValueError(f"actor has layers {sorted(others)}; only Linear, ReLU and Tanh export")
    arrays: dict[str, np.ndarray] = {}
    for i, lin in enumerate(linears):
        arrays[f"layers.{i}.weight"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"layers.{i}.bias"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    if isinstance(fe, NormalizedFlatten):
        arrays["obs_mean"] = fe.mean.cpu().numpy().astype(np.float32)
        arrays["obs_scale"] = fe.scale.cpu().numpy().astype(np.float32)
        arrays["obs_clip"] = np.array(fe.clip, dtype=np.float32)
    act = {type(m).__name__ for m in hidden if not isinstance(m, nn.Linear)}
    arrays["activation"] = np.array(1 if act == {"Tanh"} else 0, dtype=np.int64)
    return arrays


def export_actor(model: BaseAlgorithm, out: str | Path) -> Path:
    """Writes ``model``'s actor to ``out`` (``.npz``, atomically); returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # A file object: given a path, np.savez would add ".npz" to the temporary name.
    with atomic_path(out) as temporary, open(temporary, "xb") as f:
        # numpy's stub types savez's keywords as arrays or allow_pickle: these are all arrays.
        np.savez(f, **actor_arrays(model))  # type: ignore[arg-type]
    return out
