"""Training agents on the native batch: configuration, demonstrations, the loop, export.

- :mod:`~trigrasp.training.config`: the TOML configuration (defaults, validation, overrides);
  needs no torch, so ``trigrasp train --check`` runs without the training stack;
- :mod:`~trigrasp.training.demos`: scripted-planner demonstrations, behaviour cloning, DAgger,
  replay pre-fill and critic warm-up;
- :mod:`~trigrasp.training.features`: the fixed observation normalisation in front of the
  networks;
- :mod:`~trigrasp.training.algorithms`: the SB3 algorithms, built from ``[algorithm]`` and
  loaded from model files;
- :mod:`~trigrasp.training.export`: the actor as a native ``.npz`` policy;
- :mod:`~trigrasp.training.checkpoints`: atomic checkpoints with a manifest, and resume;
- :mod:`~trigrasp.training.callbacks`: held-out evaluation, learning curve and checkpoints
  during a run;
- :mod:`~trigrasp.training.loop`: :func:`train`, one run from start (or resume) to end.

The configuration names are imported with the package; the others need the ``train`` extra
(torch, Stable-Baselines3) and are imported on first use, so that importing the package
does not import torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from trigrasp.training.config import (
    ALGORITHMS,
    DEFAULTS,
    NOISES,
    ConfigError,
    builtin_names,
    eval_env,
    load_config,
    load_run_config,
    parse_override,
    train_env,
    validate,
)

if TYPE_CHECKING:
    from trigrasp.training.algorithms import (
        ALGORITHM_CLASSES,
        DDPGRun,
        SACRun,
        TD3Run,
        load_model,
        make_model,
    )
    from trigrasp.training.callbacks import HeldOutEval
    from trigrasp.training.checkpoints import (
        latest_checkpoint,
        restore_checkpoint,
        verify_checkpoint,
        write_checkpoint,
    )
    from trigrasp.training.demos import (
        behaviour_clone,
        collect_demos,
        critic_warmup,
        dagger,
        prefill,
        warm_start,
    )
    from trigrasp.training.export import actor_arrays, export_actor
    from trigrasp.training.features import NormalizedFlatten, observation_normalization
    from trigrasp.training.loop import train

#: The names that need torch, by the submodule that defines them.
_NEED_TORCH: dict[str, str] = {
    **dict.fromkeys(
        ("ALGORITHM_CLASSES", "DDPGRun", "SACRun", "TD3Run", "load_model", "make_model"),
        "algorithms",
    ),
    "HeldOutEval": "callbacks",
    **dict.fromkeys(
        ("latest_checkpoint", "restore_checkpoint", "verify_checkpoint", "write_checkpoint"),
        "checkpoints",
    ),
    **dict.fromkeys(
        (
            "behaviour_clone",
            "collect_demos",
            "critic_warmup",
            "dagger",
            "prefill",
            "warm_start",
        ),
        "demos",
    ),
    **dict.fromkeys(("actor_arrays", "export_actor"), "export"),
    **dict.fromkeys(("NormalizedFlatten", "observation_normalization"), "features"),
    "train": "loop",
}


def __getattr__(name: str) -> Any:
    """The torch-dependent names, imported from their submodule on first use."""
    module = _NEED_TORCH.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


__all__ = [
    "ALGORITHMS",
    "ALGORITHM_CLASSES",
    "DDPGRun",
    "DEFAULTS",
    "HeldOutEval",
    "NOISES",
    "NormalizedFlatten",
    "SACRun",
    "TD3Run",
    "ConfigError",
    "actor_arrays",
    "behaviour_clone",
    "builtin_names",
    "collect_demos",
    "critic_warmup",
    "dagger",
    "eval_env",
    "export_actor",
    "latest_checkpoint",
    "load_config",
    "load_model",
    "load_run_config",
    "make_model",
    "observation_normalization",
    "parse_override",
    "prefill",
    "restore_checkpoint",
    "train",
    "train_env",
    "validate",
    "verify_checkpoint",
    "warm_start",
    "write_checkpoint",
]
