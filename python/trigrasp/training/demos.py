"""Scripted-planner demonstrations and the warm start built on them (``[demos]``).

The perception-driven planner of the native core grasps most objects; its episodes on the
training objects give the actor a behaviour-cloning start (optionally refined with DAgger:
the actor drives, the planner labels), fill the replay buffer, and warm up the critic, so
reinforcement learning starts from a policy that already grasps instead of a random one.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from torch.nn import functional as F

from trigrasp import _native
from trigrasp.sb3 import GraspSB3VecEnv
from trigrasp.training.config import train_env

#: A log line sink (``print``, ``click.echo``).
Log = Callable[[str], Any]
#: An actor: observations [N, D] to actions [N, 4].
Actor = Callable[[np.ndarray], np.ndarray]

#: Arrays of a demonstration set, each [steps, environments, ...].
DEMO_KEYS = ("obs", "next_obs", "action", "expert", "reward", "done", "timeout")


def collect_demos(
    config: dict[str, Any],
    log: Log = print,
    actor: Actor | None = None,
    episodes: int | None = None,
    seed_offset: int = 0,
) -> dict[str, np.ndarray]:
    """Scripted-planner episodes on the training objects.

    A share of the steps executes the planner's action plus Gaussian noise (DART), so the
    demonstrations also cover the states a slightly wrong actor visits; the label is always
    the planner's own action. With ``actor`` (observations -> actions) the actor's actions
    are executed instead and the planner only labels (DAgger).
    """
    d, run = config["demos"], config["run"]
    target = d["episodes"] if episodes is None else episodes
    env_cfg = train_env(config)
    cfg_json = json.dumps(env_cfg)
    env = GraspSB3VecEnv(
        run["num_envs"], env_cfg, threads=run["threads"], seed=run["seed"] + 7 + seed_offset
    )
    rng = np.random.default_rng(run["seed"] + 11 + seed_offset)
    obs = env.reset()
    buf: dict[str, list[Any]] = {k: [] for k in DEMO_KEYS}
    finished = successes = 0
    fraction = 0.0 if actor is not None else d["noise_fraction"]
    noisy = rng.random((env.num_envs,)) < fraction
    while finished < target:
        expert = _native.scripted_actions(cfg_json, obs)
        action = expert.copy() if actor is None else np.asarray(actor(obs), dtype=np.float32)
        noise = rng.normal(0.0, d["noise_sigma"], size=action.shape).astype(np.float32)
        action[noisy] += noise[noisy]
        action = np.clip(action, -1.0, 1.0)
        next_obs, reward, done, infos = env.step(action)
        real_next = next_obs.copy()
        for i, info in enumerate(infos):
            if done[i]:
                real_next[i] = info["terminal_observation"]
                finished += 1
                successes += int(info["is_success"])
                noisy[i] = rng.random() < fraction
        buf["obs"].append(obs)
        buf["next_obs"].append(real_next)
        buf["action"].append(action)
        buf["expert"].append(expert)
        buf["reward"].append(reward)
        buf["done"].append(done)
        buf["timeout"].append(np.array([i["TimeLimit.truncated"] for i in infos]))
        obs = next_obs
    who = "scripted" if actor is None else "actor (DAgger, planner labels)"
    log(f"demos: {finished} {who} episodes, {successes} lift-verified (training criterion)")
    return {k: np.stack(v) for k, v in buf.items()}


def behaviour_clone(
    model: OffPolicyAlgorithm, demos: dict[str, np.ndarray], config: dict[str, Any]
) -> float:
    """Fits the actor to the planner's actions (MSE); returns the last epoch's loss."""
    d = config["demos"]
    obs = th.as_tensor(demos["obs"].reshape(-1, demos["obs"].shape[-1]))
    # tanh never reaches +-1: aim a little inside so the pre-activations stay finite.
    target = th.as_tensor(
        np.clip(demos["expert"].reshape(-1, demos["expert"].shape[-1]), -0.97, 0.97)
    )
    if not isinstance(model, SAC | TD3):
        raise TypeError(f"{type(model).__name__}: behaviour cloning needs a TD3, DDPG or SAC actor")
    actor = model.actor
    opt = th.optim.Adam(actor.parameters(), lr=d["bc_learning_rate"])
    gen = th.Generator().manual_seed(config["run"]["seed"])
    loss_value = float("nan")
    for _ in range(d["bc_epochs"]):
        perm = th.randperm(len(obs), generator=gen)
        total = 0.0
        for start in range(0, len(obs), d["bc_batch_size"]):
            idx = perm[start : start + d["bc_batch_size"]]
            if isinstance(model, SAC):
                pred = actor(obs[idx], deterministic=True)
            else:
                pred = actor(obs[idx])
            loss = F.mse_loss(pred, target[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        loss_value = total / len(obs)
    if isinstance(model, TD3):
        model.actor_target.load_state_dict(model.actor.state_dict())
    return loss_value


def dagger(
    model: OffPolicyAlgorithm,
    demos: dict[str, np.ndarray],
    config: dict[str, Any],
    log: Log = print,
) -> dict[str, np.ndarray]:
    """``demos.dagger_iterations`` rounds of DAgger after a first behaviour cloning.

    Each round runs the current actor for ``demos.dagger_episodes`` episodes with the planner
    labelling its states, adds them to the demonstrations and clones again; returns the
    grown demonstration set.
    """
    d = config["demos"]

    def current(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    for it in range(d["dagger_iterations"]):
        more = collect_demos(config, log, current, d["dagger_episodes"], 1000 * (it + 1))
        demos = {k: np.concatenate([demos[k], more[k]]) for k in demos}
        loss = behaviour_clone(model, demos, config)
        steps = demos["obs"].shape[0] * demos["obs"].shape[1]
        log(f"DAgger iteration {it + 1}: {steps} labelled steps, MSE {loss:.4f}")
    return demos


def prefill(model: OffPolicyAlgorithm, demos: dict[str, np.ndarray]) -> int:
    """Adds the demonstration transitions to the replay buffer; returns how many."""
    rb = model.replay_buffer
    assert rb is not None
    n = demos["obs"].shape[0]
    for t in range(n):
        infos = [{"TimeLimit.truncated": bool(x)} for x in demos["timeout"][t]]
        rb.add(
            demos["obs"][t],
            demos["next_obs"][t],
            demos["action"][t],
            demos["reward"][t],
            demos["done"][t],
            infos,
        )
    return int(n * demos["obs"].shape[1])


def critic_warmup(model: OffPolicyAlgorithm, steps: int) -> None:
    """TD3/DDPG critic updates on the buffer with the actor held fixed.

    The first actor updates then follow a critic that already knows the warm-started
    policy's values instead of a random one.
    """
    if steps <= 0 or not isinstance(model, TD3):
        return
    policy = model.policy
    assert model.replay_buffer is not None
    for _ in range(steps):
        data = model.replay_buffer.sample(model.batch_size, env=model._vec_normalize_env)
        with th.no_grad():
            noise = data.actions.clone().normal_(0, model.target_policy_noise)
            noise = noise.clamp(-model.target_noise_clip, model.target_noise_clip)
            next_a = (model.actor_target(data.next_observations) + noise).clamp(-1, 1)
            next_q = th.cat(model.critic_target(data.next_observations, next_a), dim=1)
            next_q, _ = th.min(next_q, dim=1, keepdim=True)
            target_q = data.rewards + (1 - data.dones) * model.gamma * next_q
        current = model.critic(data.observations, data.actions)
        loss = sum(F.mse_loss(q, target_q) for q in current)
        policy.critic.optimizer.zero_grad()
        loss.backward()  # type: ignore[union-attr]
        policy.critic.optimizer.step()
        with th.no_grad():
            for p, tp in zip(
                model.critic.parameters(), model.critic_target.parameters(), strict=True
            ):
                tp.mul_(1 - model.tau).add_(model.tau * p)


def warm_start(
    model: OffPolicyAlgorithm,
    demos: dict[str, np.ndarray],
    config: dict[str, Any],
    log: Log = print,
) -> None:
    """Behaviour cloning (and DAgger), replay pre-fill and critic warm-up, as ``[demos]`` asks."""
    d = config["demos"]
    if d["bc_epochs"] > 0:
        loss = behaviour_clone(model, demos, config)
        log(f"behaviour cloning: {d['bc_epochs']} epochs, MSE {loss:.4f}")
        demos = dagger(model, demos, config, log)
    if d["prefill"]:
        n = prefill(model, demos)
        log(f"replay buffer pre-filled with {n} demonstration transitions")
        critic_warmup(model, d["critic_warmup_steps"])
