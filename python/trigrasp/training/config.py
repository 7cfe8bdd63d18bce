"""Training configuration: TOML tables, defaults, validation and overrides.

This module needs no torch: ``trigrasp train --help`` and configuration checks work without
the training stack. The training loop itself is in :mod:`trigrasp.training.loop`.

Tables:

- ``[env]``: the native ``TaskConfig`` keys, used for evaluation (the lift-verified criterion:
  lift at least ``grasp.success_height`` and hold ``grasp.hold_time``);
- ``[train_env]``: overrides of ``[env]`` for the training environments only (a shaped reward,
  a shorter hold); evaluation never sees them;
- ``[objects]``: ``train`` and ``eval`` object sets (never overlapping): names and tables of
  files (``{ dir = "path/to/my_objects", fit_extent = 0.08 }``, paths relative to the TOML
  file; :mod:`trigrasp.objects`), no file (by content) in both;
- ``[algorithm]``: SB3 algorithm and hyperparameters (SPEC section 7 by default);
- ``[demos]``: scripted-planner demonstrations (behaviour-cloning warm start, replay pre-fill);
- ``[run]``: environments, budget, evaluation and checkpoint cadence, seed, output folder.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from trigrasp import _native
from trigrasp.config import ConfigError, check_values, merge, to_json
from trigrasp.objects import absolute_paths

#: Every key with its default; a key not listed here is refused.
DEFAULTS: dict[str, Any] = {
    "env": {},
    "train_env": {},
    "objects": {"train": ["procedural"], "eval": []},
    "algorithm": {
        "name": "td3",
        "learning_rate": 1e-3,
        "actor_learning_rate": 0.0,
        "batch_size": 512,
        "tau": 5e-3,
        "gamma": 0.99,
        "net_arch": [400, 300],
        "noise": "gaussian",
        "noise_sigma": 0.1,
        "buffer_size": 200_000,
        "learning_starts": 0,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_delay": 2,
        "planner_prior": 0.0,
        "device": "cpu",
    },
    "demos": {
        "episodes": 0,
        "noise_sigma": 0.3,
        "noise_fraction": 0.5,
        "bc_epochs": 0,
        "dagger_iterations": 0,
        "dagger_episodes": 200,
        "bc_batch_size": 256,
        "bc_learning_rate": 1e-3,
        "prefill": True,
        "critic_warmup_steps": 0,
        "normalize_observations": True,
    },
    "run": {
        "num_envs": 4,
        "threads": 0,
        "total_timesteps": 20_000,
        "eval_every": 2_000,
        "eval_episodes": 2,
        "eval_seed": 100_000,
        "checkpoint_every": 5_000,
        "seed": 0,
        "out": "runs/td3",
        "progress_bar": True,
    },
}

ALGORITHMS = ("td3", "sac", "ddpg")
NOISES = ("gaussian", "ou", "none")
#: Tables whose contents go to the native task and are validated there.
_FREE_TABLES = ("env", "train_env")


#: The value types of the training tables, in words.
_TYPE_NAMES = {
    bool: "true or false",
    int: "an integer",
    float: "a number",
    str: "a string",
    list: "a list",
}


def _check_keys(given: dict[str, Any]) -> None:
    for table, body in given.items():
        if table not in DEFAULTS:
            raise ConfigError(f"unknown table [{table}]; known: {', '.join(DEFAULTS)}")
        if not isinstance(body, dict):
            raise ConfigError(f"[{table}] must be a table")
        if table in _FREE_TABLES:
            continue
        for key, value in body.items():
            if key not in DEFAULTS[table]:
                raise ConfigError(f"unknown key {table}.{key}; known: {', '.join(DEFAULTS[table])}")
            default = DEFAULTS[table][key]
            ok = isinstance(value, bool) == isinstance(default, bool) and (
                isinstance(value, type(default))
                or (isinstance(default, float) and isinstance(value, int))
            )
            if not ok:
                raise ConfigError(
                    f"{table}.{key} = {value!r}; expected {_TYPE_NAMES[type(default)]}"
                )


def parse_override(text: str) -> tuple[list[str], Any]:
    """``key.path=value`` as (path, value); the value is TOML (strings may go unquoted)."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    path = [p for p in key.strip().split(".") if p]
    if len(path) < 2:
        raise ConfigError(f"override {text!r}: expected table.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return path, value


def override_layer(text: str) -> dict[str, Any]:
    """An override ``table.key=value`` as a configuration layer: ``{table: {key: value}}``."""
    path, value = parse_override(text)
    return path_layer(path, value)


def path_layer(path: list[str], value: Any) -> dict[str, Any]:
    """``value`` at the key path ``path`` as a configuration layer."""
    layer: dict[str, Any] = {path[-1]: value}
    for key in reversed(path[:-1]):
        layer = {key: layer}
    return layer


def dotted_layer(key: str, value: Any) -> dict[str, Any]:
    """``value`` at the dotted key ``key`` (``table.key``, as ``--set`` takes) as a layer."""
    path = [p for p in key.split(".") if p]
    if len(path) < 2:
        raise ConfigError(f"{key!r}: expected table.key")
    return path_layer(path, value)


def builtin_names() -> list[str]:
    """Names of the 24 built-in objects."""
    return [o["name"] for o in _native.objects_list()]


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML configuration file as tables; :class:`ConfigError` names the file on failure."""
    try:
        return tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not TOML: {e}") from e
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot be read: {e}") from e


def load_config(
    path: str | Path | None,
    overrides: list[str] | tuple[str, ...] = (),
    base: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
    *,
    task: bool = True,
) -> dict[str, Any]:
    """The resolved configuration: the layers merged (:func:`trigrasp.config.merge`), validated.

    Bottom first: :data:`DEFAULTS`, ``base`` (a resumed run's configuration), the TOML file at
    ``path``, each of ``overrides`` (``table.key=value``) in order, then ``settings`` (values
    by dotted key, as ``--set`` names them: a sweep's trial). ``task=False`` leaves out
    the native check of the task tables (:func:`validate`), for a caller that changed none
    of them since it checked them.
    """
    layers: list[Mapping[str, Any]] = [] if base is None else [base]
    if path is not None:
        layers.append(_objects_relative_to(read_toml(path), Path(path).absolute().parent))
    layers += [override_layer(o) for o in overrides]
    layers += [dotted_layer(k, v) for k, v in (settings or {}).items()]
    given = merge({}, *layers)
    _check_keys(given)
    check_values(given)
    config = merge(DEFAULTS, given)
    validate(config, task=task)
    return config


def _objects_relative_to(tables: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``tables`` with the relative file paths of its ``[objects]`` lists made absolute.

    A run file names its objects relative to itself: ``folder`` is the TOML file's.
    """
    objects = tables.get("objects")
    if not isinstance(objects, dict):
        return tables
    fixed = dict(objects)
    for key in ("train", "eval"):
        if isinstance(fixed.get(key), list):
            fixed[key] = absolute_paths(fixed[key], folder)
    return {**tables, "objects": fixed}


def load_run_config(
    run_dir: str | Path,
    path: str | Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
) -> dict[str, Any]:
    """The configuration of a resumed run, layered over the one it wrote.

    The run's ``config.json`` is the base layer of :func:`load_config`, with the file at
    ``path`` and ``overrides`` over it.

    Raises :class:`ConfigError` naming the file when it cannot be read or is not a JSON
    table, and as :func:`load_config` does.
    """
    file = Path(run_dir) / "config.json"
    try:
        base = json.loads(file.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"{file}: {e}") from e
    if not isinstance(base, dict):
        raise ConfigError(f"{file}: expected a JSON object, got {type(base).__name__}")
    return load_config(path, overrides, base)


def validate(config: dict[str, Any], *, task: bool = True) -> None:
    """Checks values and the object split; the task tables are checked by the native core.

    ``task=False`` skips the native check (building a batch of each task configuration).
    """
    alg = config["algorithm"]
    if alg["name"] not in ALGORITHMS:
        raise ConfigError(f"algorithm.name = {alg['name']!r}; expected one of {ALGORITHMS}")
    if alg["noise"] not in NOISES:
        raise ConfigError(f"algorithm.noise = {alg['noise']!r}; expected one of {NOISES}")
    if not alg["net_arch"] or not all(isinstance(w, int) and w > 0 for w in alg["net_arch"]):
        raise ConfigError(f"algorithm.net_arch = {alg['net_arch']!r}; expected positive widths")
    for key in ("learning_rate", "batch_size", "gamma", "tau"):
        if not alg[key] > 0:
            raise ConfigError(f"algorithm.{key} = {alg[key]!r}; expected > 0")
    prior = alg["planner_prior"]
    if not 0.0 <= prior <= 100.0:
        raise ConfigError(f"algorithm.planner_prior = {prior!r}; expected a number in [0, 100]")
    if prior > 0 and alg["name"] != "td3":
        raise ConfigError(
            f"algorithm.planner_prior = {prior!r} with algorithm.name = {alg['name']!r};"
            " the planner prior is TD3's (expected 0 for sac and ddpg)"
        )
    run = config["run"]
    for key in ("num_envs", "total_timesteps", "eval_every", "eval_episodes", "checkpoint_every"):
        if run[key] < 1:
            raise ConfigError(f"run.{key} = {run[key]!r}; expected >= 1")
    objs = config["objects"]
    for key in ("train", "eval"):
        for i, entry in enumerate(objs[key]):
            if not isinstance(entry, str | dict):
                raise ConfigError(
                    f"objects.{key}[{i}] = {entry!r}: expected an object name or a table of"
                    ' files ({ dir = "path/to/my_objects", fit_extent = 0.08 })'
                )
    for table in _FREE_TABLES:
        if "objects" in config[table]:
            raise ConfigError(f"{table}.objects: declare object sets in [objects] train / eval")

    def names(entries: list[Any]) -> set[str]:
        # An empty set is the 24 built-ins; a set of files alone names none of them.
        if not entries:
            return set(builtin_names())
        return {e for e in entries if isinstance(e, str)}

    if "action" in config["train_env"]:
        # The actor trained in [train_env] is the one evaluated and exported under [env].
        raise ConfigError(
            "train_env.action: the policy acts in one action space; set action in [env]"
        )
    mixed = sorted(names(objs["train"]) & names(objs["eval"]))
    if mixed:
        raise ConfigError(f"objects: {', '.join(mixed)} in both the training and the held-out set")
    if not task:
        return
    # The native core refuses unknown keys and out-of-range values, naming them; the file
    # objects are resolved (folders scanned, files hashed, names checked) but not loaded.
    for name, cfg in (("env", eval_env(config)), ("train_env", train_env(config))):
        try:
            _native.task_config(to_json(cfg))
            if any(isinstance(e, dict) for e in cfg["objects"]):
                _native.resolve_objects(json.dumps(cfg["objects"]))
        except _native.TriGraspError as e:
            raise ConfigError(f"[{name}]: {e}") from e
    if any(isinstance(e, dict) for e in objs["train"]) and any(
        isinstance(e, dict) for e in objs["eval"]
    ):
        try:
            _native.check_object_split(json.dumps(objs["train"]), json.dumps(objs["eval"]))
        except _native.TriGraspError as e:
            raise ConfigError(f"objects: {e}") from e


def eval_env(config: Mapping[str, Any]) -> dict[str, Any]:
    """The task configuration of evaluation: ``[env]`` with the held-out objects."""
    return merge(config["env"], {"objects": list(config["objects"]["eval"])})


def zero_action_is_planner(task: Mapping[str, Any]) -> bool:
    """Whether zeros are the scripted planner's action in the task configuration ``task``.

    True under residual actions (``action.residual_scale`` above 0) and under the grasp
    choice (``action.kind = "grasp"``): the native ``TaskConfig::zero_action_is_planner``.
    """
    return _native.zero_action_is_planner(to_json(task))


def train_env(config: Mapping[str, Any]) -> dict[str, Any]:
    """The task configuration of training: ``[env]``, then ``[train_env]``, training objects."""
    return merge(config["env"], config["train_env"], {"objects": list(config["objects"]["train"])})
