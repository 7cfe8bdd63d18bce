"""The SB3 algorithms a run trains (TD3, SAC, DDPG): construction from ``[algorithm]``, loading.

Each algorithm is SB3's own with one addition, a separate actor learning rate
(``algorithm.actor_learning_rate``): a warm-started actor wants smaller steps than its critic.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
)
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from trigrasp.training.features import NormalizedFlatten


class _ActorLR:
    """Mixin: a separate actor learning rate.

    SB3 resets both optimisers to ``learning_rate`` at every ``train`` call; this then gives
    the actor its own rate (0: the shared ``learning_rate``).
    """

    actor_learning_rate: float = 0.0

    def _update_learning_rate(self, optimizers: Any) -> None:
        super()._update_learning_rate(optimizers)  # type: ignore[misc]
        lr = getattr(self, "actor_learning_rate", 0.0)
        actor = getattr(self, "actor", None)
        if lr > 0 and actor is not None and hasattr(actor, "optimizer"):
            for group in actor.optimizer.param_groups:
                group["lr"] = lr


class TD3Run(_ActorLR, TD3):
    """TD3 with a separate actor learning rate and an optional pull towards the planner.

    ``planner_prior`` (``algorithm.planner_prior``, 0: off) is for actions whose zeros are
    the scripted planner (residual actions, the grasp choice): the actor's loss becomes
    ``-Q / mean|Q| + planner_prior * mean(a^2)``, TD3+BC's normalised critic term with the
    planner (zero) as the behaviour, so the actor leaves the planner only where its critic
    sees a gain worth the distance, not where the critic is merely unsure.
    """

    planner_prior: float = 0.0

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """SB3's TD3 update, with the planner prior in the actor's loss when it is set."""
        prior = float(getattr(self, "planner_prior", 0.0))
        if prior <= 0.0:
            super().train(gradient_steps, batch_size)
            return
        import torch  # the train extra; imported here like the rest of SB3's torch use
        import torch.nn.functional as F
        from stable_baselines3.common.utils import polyak_update

        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr, unused-ignore]
            with torch.no_grad():
                smoothing = torch.randn_like(batch.actions) * self.target_policy_noise
                smoothing = smoothing.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(batch.next_observations) + smoothing).clamp(-1, 1)
                next_q = torch.cat(self.critic_target(batch.next_observations, next_actions), dim=1)
                next_q = next_q.min(dim=1, keepdim=True).values
                discounts = getattr(batch, "discounts", None)
                gamma = self.gamma if discounts is None else discounts
                target = batch.rewards + (1 - batch.dones) * gamma * next_q
            critic_loss = sum(
                (F.mse_loss(q, target) for q in self.critic(batch.observations, batch.actions)),
                torch.zeros(()),
            )
            critic_losses.append(float(critic_loss.item()))
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                actions = self.actor(batch.observations)
                q = self.critic.q1_forward(batch.observations, actions)
                scale = q.abs().mean().detach().clamp(min=1e-6)
                actor_loss = -(q / scale).mean() + prior * actions.pow(2).mean()
                actor_losses.append(float(actor_loss.item()))
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(
                    self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0
                )
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))


class SACRun(_ActorLR, SAC):
    """SAC with a separate actor learning rate."""


class DDPGRun(_ActorLR, DDPG):
    """DDPG with a separate actor learning rate."""


#: The class of each ``algorithm.name``.
ALGORITHM_CLASSES: dict[str, type[OffPolicyAlgorithm]] = {
    "td3": TD3Run,
    "sac": SACRun,
    "ddpg": DDPGRun,
}


def make_model(
    config: dict[str, Any], env: VecEnv, norm: dict[str, list[float]] | None
) -> OffPolicyAlgorithm:
    """A fresh model of ``[algorithm]`` on ``env``.

    ``norm`` (from :func:`trigrasp.training.features.observation_normalization`) puts a
    :class:`NormalizedFlatten` in front of the actor and the critic; None leaves the
    observations as they are.
    """
    alg, run = config["algorithm"], config["run"]
    cls = ALGORITHM_CLASSES[alg["name"]]
    shape = env.action_space.shape
    assert shape is not None
    n_act = shape[0]
    noise: ActionNoise | None = None
    if alg["noise"] == "gaussian":
        noise = NormalActionNoise(np.zeros(n_act), alg["noise_sigma"] * np.ones(n_act))
    elif alg["noise"] == "ou":
        noise = OrnsteinUhlenbeckActionNoise(np.zeros(n_act), alg["noise_sigma"] * np.ones(n_act))
    policy_kwargs: dict[str, Any] = {"net_arch": list(alg["net_arch"])}
    if norm is not None:
        policy_kwargs["features_extractor_class"] = NormalizedFlatten
        policy_kwargs["features_extractor_kwargs"] = norm
    kwargs: dict[str, Any] = {
        "learning_rate": alg["learning_rate"],
        "batch_size": alg["batch_size"],
        "tau": alg["tau"],
        "gamma": alg["gamma"],
        "buffer_size": alg["buffer_size"],
        "learning_starts": alg["learning_starts"],
        "train_freq": alg["train_freq"],
        "gradient_steps": alg["gradient_steps"],
        "action_noise": noise,
        "policy_kwargs": policy_kwargs,
        "tensorboard_log": None,
        "seed": run["seed"],
        "device": alg["device"],
        "verbose": 0,
    }
    if alg["name"] == "td3":
        kwargs["policy_delay"] = alg["policy_delay"]
    if alg["name"] == "sac":
        kwargs.pop("action_noise")
    return cls("MlpPolicy", env, **kwargs)


def zero_actor_output(model: OffPolicyAlgorithm) -> None:
    """Zeroes the actor's output layer (and its target's): the actor then outputs zeros.

    Under residual actions and the grasp choice zeros are the scripted planner, so a
    run starts at the planner without behaviour cloning; the hidden layers keep their random
    initialisation, and the first updates of the output layer open the gradient to them.
    """
    import torch  # the train extra; imported here like the rest of SB3's torch use

    for name in ("actor", "actor_target"):
        actor = getattr(model, name, None)
        if actor is None:
            continue
        heads = [m for m in actor.mu.modules() if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            heads[-1].weight.zero_()
            heads[-1].bias.zero_()


def set_actor_learning_rate(model: OffPolicyAlgorithm, lr: float) -> None:
    """A separate actor learning rate (0: the shared ``learning_rate``)."""
    model.actor_learning_rate = lr  # type: ignore[attr-defined, unused-ignore]


def set_planner_prior(model: OffPolicyAlgorithm, weight: float) -> None:
    """The planner prior of a TD3 run (:class:`TD3Run`; 0: off)."""
    model.planner_prior = weight  # type: ignore[attr-defined, unused-ignore]


def load_model(path: str | Path, device: str = "cpu") -> OffPolicyAlgorithm:
    """Loads an SB3 model zip of any supported algorithm (tried in turn)."""
    last: Exception | None = None
    custom_objects = moved_class_objects(path)
    for cls in (TD3Run, SACRun, DDPGRun, TD3, SAC, DDPG):
        try:
            return cls.load(path, device=device, custom_objects=custom_objects)
        except Exception as e:  # noqa: BLE001 - the next class may fit
            last = e
    raise ValueError(f"{path}: not a TD3, SAC or DDPG model ({last})")


#: Module paths that a model file may name for a class defined elsewhere today, and that
#: module: SB3 pickles the feature extractor class by its import path.
MOVED_MODULES: dict[str, str] = {"trigrasp.train_loop": "trigrasp.training.features"}


class _MovedModuleUnpickler(pickle.Unpickler):
    """Reads a pickle, looking its classes up under :data:`MOVED_MODULES`'s new paths."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(MOVED_MODULES.get(module, module), name)


def moved_class_objects(path: str | Path) -> dict[str, Any] | None:
    """SB3 ``custom_objects`` for a model file that names a moved module (None otherwise).

    Every item of the file's ``data`` whose pickle names a module of :data:`MOVED_MODULES`
    is read with the new path, so that SB3 does not try to import the old one. A file that
    cannot be read here gives None: SB3's own load then reports what is wrong with it.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        objects: dict[str, Any] = {}
        for key, item in data.items():
            if not (isinstance(item, dict) and ":serialized:" in item):
                continue
            raw = base64.b64decode(item[":serialized:"].encode())
            if any(old.encode() in raw for old in MOVED_MODULES):
                objects[key] = _MovedModuleUnpickler(io.BytesIO(raw)).load()
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, pickle.UnpicklingError):
        return None
    return objects or None
