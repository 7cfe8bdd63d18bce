"""Checkpoints of a training run: save, verify against the manifest, resume.

A checkpoint folder ``checkpoints/step_N`` holds the model (``model.zip``), its replay buffer
(``replay_buffer.pkl``), the episodes in flight (``env.json``), the RNG states (``rng.pt``)
and the run's counters and curve (``state.json``), each listed with its SHA-256 in
``MANIFEST.json``. A run resumed from it continues exactly as the uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from trigrasp._io import fsync_path
from trigrasp.sb3 import GraspSB3VecEnv
from trigrasp.training.algorithms import ALGORITHM_CLASSES, moved_class_objects

#: The files every complete checkpoint holds besides its manifest.
CHECKPOINT_FILES = frozenset({"model.zip", "replay_buffer.pkl", "env.json", "rng.pt", "state.json"})


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_checkpoint(run_dir: Path, model: OffPolicyAlgorithm, state: dict[str, Any]) -> Path:
    """Model, replay buffer, episodes in flight, RNG states and counters, atomically.

    Written to ``checkpoints/step_N`` at the start of a rollout (after the gradient steps of
    the previous one), where the model, its replay buffer, its last observation and the
    environments agree: a run resumed from it continues exactly as the uninterrupted run.

    Written into a temporary folder, every file fsynced and listed with its SHA-256 in
    ``MANIFEST.json``, then the folder is renamed into place: a crash leaves either the old
    checkpoint set or the complete new one.
    """
    ckdir = run_dir / "checkpoints"
    ckdir.mkdir(parents=True, exist_ok=True)
    final = ckdir / f"step_{state['num_timesteps']:09d}"
    tmp = ckdir / f".tmp_{final.name}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    model.save(tmp / "model.zip")
    model.save_replay_buffer(tmp / "replay_buffer.pkl")
    env = model.get_env()
    if not isinstance(env, GraspSB3VecEnv):
        raise TypeError("checkpoints need the native GraspSB3VecEnv (its episodes are saved)")
    (tmp / "env.json").write_text(env.snapshot())
    rng = {
        "torch": th.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        # SB3 draws its warm-up actions from the action space's own generator.
        "action_space": model.action_space.np_random.bit_generator.state,
    }
    th.save(rng, tmp / "rng.pt")
    (tmp / "state.json").write_text(json.dumps(state, indent=1))
    manifest = {}
    for f in sorted(tmp.iterdir()):
        fsync_path(f)
        manifest[f.name] = _sha256(f)
    (tmp / "MANIFEST.json").write_text(json.dumps(manifest, indent=1))
    fsync_path(tmp / "MANIFEST.json")
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    fsync_path(ckdir)
    return final


def verify_checkpoint(path: Path) -> bool:
    """Whether every file of the checkpoint matches its manifest checksum."""
    try:
        manifest = json.loads((path / "MANIFEST.json").read_text())
    except (OSError, ValueError):
        return False
    if not CHECKPOINT_FILES <= set(manifest):
        return False
    return all((path / n).is_file() and _sha256(path / n) == h for n, h in manifest.items())


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint (checksums verified), or None."""
    ckdir = run_dir / "checkpoints"
    if not ckdir.is_dir():
        return None
    for path in sorted((p for p in ckdir.glob("step_*") if p.is_dir()), reverse=True):
        if verify_checkpoint(path):
            return path
    return None


def restore_checkpoint(
    checkpoint: Path, config: dict[str, Any], env: GraspSB3VecEnv
) -> tuple[OffPolicyAlgorithm, dict[str, Any]]:
    """The model and run state of ``checkpoint``, with ``env`` and the RNGs restored to it.

    Raises RuntimeError when the restored environments do not reproduce the model's last
    observation (a checkpoint of another build or object set).
    """
    state: dict[str, Any] = json.loads((checkpoint / "state.json").read_text())
    # force_reset=False keeps the saved last observation: the environments are restored to it
    # below instead of being reset.
    model = ALGORITHM_CLASSES[config["algorithm"]["name"]].load(
        checkpoint / "model.zip",
        env=env,
        device=config["algorithm"]["device"],
        force_reset=False,
        custom_objects=moved_class_objects(checkpoint / "model.zip"),
    )
    model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
    # After load: loading re-seeds every generator from the run's seed.
    rng = th.load(checkpoint / "rng.pt", weights_only=False)
    th.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])
    random.setstate(rng["python"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]
    obs = env.restore((checkpoint / "env.json").read_text())
    if model._last_obs is None or not np.array_equal(obs, model._last_obs):  # type: ignore[arg-type, unused-ignore]
        raise RuntimeError(
            f"{checkpoint}: the restored environments do not match the model's last observation"
            " (a different build or object set?)"
        )
    return model, state
