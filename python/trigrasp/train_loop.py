"""The training loop (needs the ``train`` extra: torch, Stable-Baselines3, TensorBoard).

One run: scripted-planner demonstrations on the training objects, an optional behaviour-
cloning warm start of the actor and critic warm-up on the demonstrations, then SB3 TD3 / SAC /
DDPG on the native batch (:class:`trigrasp.sb3.GraspSB3VecEnv`). Every ``eval_every`` steps
the current actor is exported to ``.npz`` and evaluated natively on the held-out objects with
the strict criterion of ``[env]``; the learning curve (held-out success against wall-clock
seconds since the run started) goes to ``curve.json`` and the best actor to ``best/``.
Checkpoints (model, replay buffer, RNG states, counters) are written atomically with a
SHA-256 manifest; ``resume`` loads the newest one whose checksums match. At the end the
training plots of :mod:`trigrasp.plots` (losses, rollout and evaluation reward and length)
are written from the run's logs.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from trigrasp import _native
from trigrasp.bundle import plot_curve
from trigrasp.evaluation import summarize
from trigrasp.plots import keep_progress_log, plot_training
from trigrasp.sb3 import GraspSB3VecEnv
from trigrasp.training import eval_env, train_env


class NormalizedFlatten(BaseFeaturesExtractor):
    """Flatten with a fixed input normalisation ``clip((x - mean) * scale, -clip, clip)``.

    The statistics come from the demonstrations and stay fixed, so the exported actor applies
    exactly the same map (``obs_mean``, ``obs_scale``, ``obs_clip`` in the ``.npz``).
    """

    def __init__(
        self, observation_space: Any, mean: list[float], scale: list[float], clip: float = 10.0
    ) -> None:
        super().__init__(observation_space, int(np.prod(observation_space.shape)))
        self.register_buffer("mean", th.tensor(mean, dtype=th.float32))
        self.register_buffer("scale", th.tensor(scale, dtype=th.float32))
        self.clip = float(clip)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """Normalised, clipped, flattened observations."""
        x = th.flatten(observations, start_dim=1)
        return th.clamp((x - self.mean) * self.scale, -self.clip, self.clip)


def actor_arrays(model: BaseAlgorithm) -> dict[str, np.ndarray]:
    """The deterministic actor of ``model`` as the native ``.npz`` arrays."""
    actor = model.policy.actor
    if isinstance(model, SAC):
        modules = list(actor.latent_pi) + [actor.mu]
    else:
        modules = list(actor.mu)
    linears = [m for m in modules if isinstance(m, nn.Linear)]
    others = {type(m).__name__ for m in modules if not isinstance(m, nn.Linear)}
    if not others <= {"ReLU", "Tanh"}:
        raise ValueError(f"actor has layers {sorted(others)}; only Linear, ReLU and Tanh export")
    arrays: dict[str, np.ndarray] = {}
    for i, lin in enumerate(linears):
        arrays[f"layers.{i}.weight"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"layers.{i}.bias"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    fe = actor.features_extractor
    if isinstance(fe, NormalizedFlatten):
        arrays["obs_mean"] = fe.mean.cpu().numpy().astype(np.float32)
        arrays["obs_scale"] = fe.scale.cpu().numpy().astype(np.float32)
        arrays["obs_clip"] = np.array(fe.clip, dtype=np.float32)
    hidden = [m for m in (list(actor.latent_pi) if isinstance(model, SAC) else modules[:-1])]
    act = {type(m).__name__ for m in hidden if not isinstance(m, nn.Linear)}
    arrays["activation"] = np.array(1 if act == {"Tanh"} else 0, dtype=np.int64)
    return arrays


def export_actor(model: BaseAlgorithm, out: str | Path) -> Path:
    """Writes ``model``'s actor to ``out`` (``.npz``, atomically)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, allow_pickle=True, **actor_arrays(model))
    os.replace(tmp, out)
    return out


def load_model(path: str | Path, device: str = "cpu") -> BaseAlgorithm:
    """Loads an SB3 model zip of any supported algorithm (tried in turn)."""
    last: Exception | None = None
    for cls in (TD3Run, SACRun, DDPGRun, TD3, SAC, DDPG):
        try:
            return cls.load(path, device=device)
        except Exception as e:  # noqa: BLE001 - the next class may fit
            last = e
    raise ValueError(f"{path}: not a TD3, SAC or DDPG model ({last})")


# --- demonstrations -----------------------------------------------------------------------


def collect_demos(
    config: dict[str, Any],
    log: Any = print,
    actor: Any = None,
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
    keys = ("obs", "next_obs", "action", "expert", "reward", "done", "timeout")
    buf: dict[str, list[Any]] = {k: [] for k in keys}
    episodes = successes = 0
    fraction = 0.0 if actor is not None else d["noise_fraction"]
    noisy = rng.random((env.num_envs,)) < fraction
    while episodes < target:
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
                episodes += 1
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
    log(f"demos: {episodes} {who} episodes, {successes} lift-verified (training criterion)")
    return {k: np.stack(v) for k, v in buf.items()}


def behaviour_clone(model: BaseAlgorithm, demos: dict[str, np.ndarray], config: dict) -> float:
    """Fits the actor to the planner's actions (MSE); returns the last epoch's loss."""
    d = config["demos"]
    obs = th.as_tensor(demos["obs"].reshape(-1, demos["obs"].shape[-1]))
    # tanh never reaches +-1: aim a little inside so the pre-activations stay finite.
    target = th.as_tensor(
        np.clip(demos["expert"].reshape(-1, demos["expert"].shape[-1]), -0.97, 0.97)
    )
    actor = model.policy.actor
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
    if hasattr(model, "actor_target"):
        model.actor_target.load_state_dict(model.actor.state_dict())
    return loss_value


def prefill(model: BaseAlgorithm, demos: dict[str, np.ndarray]) -> int:
    """Adds the demonstration transitions to the replay buffer; returns how many."""
    rb = model.replay_buffer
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
    return n * demos["obs"].shape[1]


def critic_warmup(model: BaseAlgorithm, steps: int) -> None:
    """TD3/DDPG critic updates on the buffer with the actor held fixed.

    The first actor updates then follow a critic that already knows the warm-started
    policy's values instead of a random one.
    """
    if steps <= 0 or not isinstance(model, TD3):
        return
    policy = model.policy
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
        loss: th.Tensor = sum(F.mse_loss(q, target_q) for q in current)
        policy.critic.optimizer.zero_grad()
        loss.backward()
        policy.critic.optimizer.step()
        with th.no_grad():
            for p, tp in zip(
                model.critic.parameters(), model.critic_target.parameters(), strict=True
            ):
                tp.mul_(1 - model.tau).add_(model.tau * p)


# --- checkpoints --------------------------------------------------------------------------


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_checkpoint(run_dir: Path, model: BaseAlgorithm, state: dict[str, Any]) -> Path:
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
        _fsync(f)
        manifest[f.name] = _sha256(f)
    (tmp / "MANIFEST.json").write_text(json.dumps(manifest, indent=1))
    _fsync(tmp / "MANIFEST.json")
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    _fsync(ckdir)
    return final


def verify_checkpoint(path: Path) -> bool:
    """Whether every file of the checkpoint matches its manifest checksum."""
    try:
        manifest = json.loads((path / "MANIFEST.json").read_text())
    except (OSError, ValueError):
        return False
    needed = {"model.zip", "replay_buffer.pkl", "env.json", "rng.pt", "state.json"}
    if not needed <= set(manifest):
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


# --- the run ------------------------------------------------------------------------------


class HeldOutEval(BaseCallback):
    """Native held-out evaluation, best-model saving, learning curve and checkpoints."""

    def __init__(self, run_dir: Path, config: dict[str, Any], state: dict[str, Any]) -> None:
        super().__init__()
        self.run_dir, self.config, self.state = run_dir, config, state
        self.eval_json = json.dumps(eval_env(config))
        self.t0 = time.monotonic() - state["wall_s"]
        run = config["run"]
        self.next_eval = state.get("next_eval", run["eval_every"])
        self.next_ckpt = state.get("next_ckpt", run["checkpoint_every"])

    def wall(self) -> float:
        """Seconds since the run started (across resumes)."""
        return time.monotonic() - self.t0

    def evaluate_now(self) -> dict[str, Any]:
        """Exports the current actor and evaluates it on the held-out objects."""
        run = self.config["run"]
        path = export_actor(self.model, self.run_dir / "eval_actor.npz")
        t = time.monotonic()
        records = _native.evaluate_policy(
            self.eval_json, str(path), run["eval_episodes"], run["eval_seed"]
        )
        s = summarize(records)
        point = {
            "timesteps": int(self.model.num_timesteps),
            "wall_s": round(self.wall(), 2),
            "eval_s": round(time.monotonic() - t, 2),
            "episodes": s["episodes"],
            "successes": s["successes"],
            "success_rate": s["success_rate"],
            "wilson_95": s["wilson_95"],
            "mean_return": s["return"]["mean"],
            "failures": s["failures"],
            "std_return": s["return"]["std"],
            "mean_length": s["length"]["mean"],
            "std_length": s["length"]["std"],
        }
        self.state["curve"].append(point)
        self.logger.record("eval/success_rate", s["success_rate"])
        self.logger.record("eval/mean_return", s["return"]["mean"])
        self.logger.record("eval/mean_length", s["length"]["mean"])
        if s["success_rate"] > self.state["best"]["success_rate"]:
            self.state["best"] = {k: point[k] for k in ("timesteps", "wall_s", "success_rate")}
            best = self.run_dir / "best"
            best.mkdir(exist_ok=True)
            self.model.save(best / "model.zip")
            export_actor(self.model, best / "actor.npz")
        (self.run_dir / "curve.json").write_text(json.dumps(self.state["curve"], indent=1))
        if self.verbose >= 0:
            lo, hi = s["wilson_95"]
            print(
                f"[eval] step {point['timesteps']} wall {point['wall_s']:.0f} s:"
                f" held-out success {100 * s['success_rate']:.1f} %"
                f" [{100 * lo:.0f}, {100 * hi:.0f}] ({s['successes']}/{s['episodes']})",
                flush=True,
            )
        return point

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        # The run's clock (set-up included, across resumes) beside SB3's time/time_elapsed,
        # which restarts with every learn call: the wall-clock axis of the training plots.
        self.logger.record("time/run_wall_s", round(self.wall(), 3))
        for info in self.locals.get("infos", []):
            if "terminal_observation" in info:
                self.logger.record_mean("rollout/success_rate", float(info["is_success"]))
        if n >= self.next_eval:
            self.evaluate_now()
            self.next_eval += self.config["run"]["eval_every"]
        return True

    def _on_rollout_start(self) -> None:
        # Here, not in _on_step: mid-step the transition just taken is not in the replay
        # buffer yet and the model's last observation is one step behind the environments.
        n = self.model.num_timesteps
        if n >= self.next_ckpt:
            every = self.config["run"]["checkpoint_every"]
            while self.next_ckpt <= n:
                self.next_ckpt += every
            self.save_checkpoint()

    def save_checkpoint(self) -> Path:
        """Writes a checkpoint of the run's current state."""
        self.state.update(
            num_timesteps=int(self.model.num_timesteps),
            wall_s=self.wall(),
            next_eval=self.next_eval,
            next_ckpt=self.next_ckpt,
        )
        return write_checkpoint(self.run_dir, self.model, self.state)


def _make_model(config: dict[str, Any], env: GraspSB3VecEnv, norm: dict | None) -> BaseAlgorithm:
    alg, run = config["algorithm"], config["run"]
    cls = {"td3": TD3Run, "sac": SACRun, "ddpg": DDPGRun}[alg["name"]]
    n_act = env.action_space.shape[0]
    noise = None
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


def _set_actor_lr(model: BaseAlgorithm, lr: float) -> None:
    """A separate actor learning rate (0: the shared ``learning_rate``)."""
    model.actor_learning_rate = lr


class _ActorLR:
    """Mixin: a separate actor learning rate.

    SB3 resets both optimisers to ``learning_rate`` at every ``train`` call; this then gives
    the actor its own rate (a warm-started actor wants smaller steps).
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
    """TD3 with a separate actor learning rate."""


class SACRun(_ActorLR, SAC):
    """SAC with a separate actor learning rate."""


class DDPGRun(_ActorLR, DDPG):
    """DDPG with a separate actor learning rate."""


_ALGOS: dict[str, type[BaseAlgorithm]] = {"td3": TD3Run, "sac": SACRun, "ddpg": DDPGRun}


def train(config: dict[str, Any], resume: Path | None = None, log: Any = print) -> dict[str, Any]:
    """Runs (or resumes) a training run; returns the final state (curve, best, counters)."""
    from stable_baselines3.common.logger import configure

    run = config["run"]
    run_dir = Path(resume or run["out"])
    run_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    env = GraspSB3VecEnv(
        run["num_envs"], train_env(config), threads=run["threads"], seed=run["seed"]
    )
    ckpt = latest_checkpoint(run_dir) if resume else None
    if ckpt is not None:
        state = json.loads((ckpt / "state.json").read_text())
        # force_reset=False keeps the saved last observation: the environments are restored
        # to it below instead of being reset.
        model = _ALGOS[config["algorithm"]["name"]].load(
            ckpt / "model.zip", env=env, device=config["algorithm"]["device"], force_reset=False
        )
        model.load_replay_buffer(ckpt / "replay_buffer.pkl")
        # After load: loading re-seeds every generator from the run's seed.
        rng = th.load(ckpt / "rng.pt", weights_only=False)
        th.set_rng_state(rng["torch"])
        np.random.set_state(rng["numpy"])
        random.setstate(rng["python"])
        model.action_space.np_random.bit_generator.state = rng["action_space"]
        obs = env.restore((ckpt / "env.json").read_text())
        if model._last_obs is None or not np.array_equal(obs, model._last_obs):
            raise RuntimeError(
                f"{ckpt}: the restored environments do not match the model's last observation"
                " (a different build or object set?)"
            )
        log(f"resumed from {ckpt} at step {state['num_timesteps']}")
        reset = False
    else:
        if resume:
            log(f"no complete checkpoint in {run_dir}; starting fresh")
        (run_dir / "config.json").write_text(json.dumps(config, indent=1))
        state = {"num_timesteps": 0, "wall_s": 0.0, "curve": [], "best": {"success_rate": -1.0}}
        demos = None
        norm = None
        if config["demos"]["episodes"] > 0:
            demos = collect_demos(config, log)
            if config["demos"]["normalize_observations"]:
                flat = demos["obs"].reshape(-1, demos["obs"].shape[-1])
                std = flat.std(axis=0)
                norm = {
                    "mean": flat.mean(axis=0).tolist(),
                    "scale": (1.0 / np.maximum(std, 1e-3)).tolist(),
                }
        model = _make_model(config, env, norm)
        if demos is not None:
            if config["demos"]["bc_epochs"] > 0:
                loss = behaviour_clone(model, demos, config)
                log(f"behaviour cloning: {config['demos']['bc_epochs']} epochs, MSE {loss:.4f}")
                for it in range(config["demos"]["dagger_iterations"]):

                    def current(obs: np.ndarray) -> np.ndarray:
                        return model.predict(obs, deterministic=True)[0]

                    more = collect_demos(
                        config, log, current, config["demos"]["dagger_episodes"], 1000 * (it + 1)
                    )
                    demos = {k: np.concatenate([demos[k], more[k]]) for k in demos}
                    loss = behaviour_clone(model, demos, config)
                    steps = demos["obs"].shape[0] * demos["obs"].shape[1]
                    log(f"DAgger iteration {it + 1}: {steps} labelled steps, MSE {loss:.4f}")
            if config["demos"]["prefill"]:
                n = prefill(model, demos)
                log(f"replay buffer pre-filled with {n} demonstration transitions")
                critic_warmup(model, config["demos"]["critic_warmup_steps"])
        state["setup_s"] = round(time.monotonic() - t_start, 2)
        # The learning curve's clock starts with the run, demonstrations and warm start
        # included: "time to 80 %" is the whole cost of a fresh run.
        state["wall_s"] = time.monotonic() - t_start
        state["curve_includes_setup"] = True
        reset = True
    _set_actor_lr(model, config["algorithm"]["actor_learning_rate"])
    if ckpt is not None:
        # SB3's CSV logger truncates progress.csv: keep the interrupted run's rows.
        keep_progress_log(run_dir / "tb")
    model.set_logger(configure(str(run_dir / "tb"), ["tensorboard", "csv"]))
    callback = HeldOutEval(run_dir, config, state)
    if ckpt is None:
        # The warm-started actor's own point on the curve (step 0).
        callback.init_callback(model)
        callback.evaluate_now()
    remaining = run["total_timesteps"] - int(state["num_timesteps"])
    if remaining > 0:
        model.learn(
            remaining,
            callback=callback,
            reset_num_timesteps=reset,
            progress_bar=run["progress_bar"],
        )
    if not state["curve"] or state["curve"][-1]["timesteps"] != model.num_timesteps:
        callback.evaluate_now()
    callback.save_checkpoint()
    model.save(run_dir / "final_model.zip")
    export_actor(model, run_dir / "final_actor.npz")
    state["time_to_80_s"] = next(
        (p["wall_s"] for p in state["curve"] if p["success_rate"] >= 0.8), None
    )
    (run_dir / "state.json").write_text(json.dumps(state, indent=1))
    plot_curve(state["curve"], run_dir / "curve.png")
    for path in plot_training(run_dir):
        log(f"wrote {path}")
    return state
