"""``trigrasp sweep``: the search space checked before anything starts, the sweep machinery
on a local Ray (Optuna, early stopping, results, resume) with a stand-in for the training,
and real training trials (torch marker)."""

import csv
import functools
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from trigrasp.cli import main
from trigrasp.config import ConfigError
from trigrasp.sweep import prepare, read_space
from trigrasp.training.config import load_config

BASE = """
[run]
total_timesteps = 400
eval_every = 100
"""

SPACE = """
"env.grasp.force" = { int = [60, 200] }

[algorithm]
learning_rate = { loguniform = [1e-4, 1e-2] }
net_arch = { choice = [[32, 32], [64, 64]] }
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def test_a_space_names_keys_as_set_does(tmp_path):
    params = read_space(write(tmp_path, "s.toml", SPACE + '[run]\n"seed" = { int = [0, 3] }\n'))
    assert [(p.key, p.kind) for p in params] == [
        ("env.grasp.force", "int"),
        ("algorithm.learning_rate", "loguniform"),
        ("algorithm.net_arch", "choice"),
        ("run.seed", "int"),
    ]
    keys = {p.key: p for p in params}
    assert keys["algorithm.net_arch"].decode(1) == [64, 64]
    assert keys["run.seed"].probes() == [0, 3]


@pytest.mark.parametrize(
    ("space", "named"),
    [
        ("[algorithm]\nlearning_rat = { uniform = [0.1, 0.2] }", "algorithm.learning_rat"),
        ("[algorithm]\nlearning_rate = { uniform = [0.2, 0.1] }", "low < high"),
        ("[algorithm]\nlearning_rate = { loguniform = [0.0, 0.1] }", "0 < low"),
        ("[algorithm]\nlearning_rate = { uniform = [0.1, nan] }", "finite"),
        ("[algorithm]\nlearning_rate = { normal = [0.1, 0.2] }", "algorithm.learning_rate"),
        ("[algorithm]\nlearning_rate = 0.1", "expected one distribution"),
        ("[algorithm]\nname = { choice = [] }", "non-empty"),
        ("[algorithm]\nname = { choice = ['td3', 'ppo'] }", "algorithm.name = 'ppo'"),
        ("[run]\nnum_envs = { uniform = [1, 8] }", "run.num_envs = 1.0"),
        ("[run]\nout = { choice = ['a', 'b'] }", "run.out: not searchable"),
        ('"env.grasp.force" = { int = [60, 300] }', "env.grasp.force = 300"),
        ('"env.grasp.forse" = { int = [60, 200] }', "env.grasp.forse"),
        ("[nothing]\nkey = { int = [1, 2] }", "nothing.key"),
        ("", "no parameter"),
    ],
)
def test_a_bad_space_is_refused_naming_the_key(tmp_path, space, named):
    config = write(tmp_path, "c.toml", BASE)
    path = write(tmp_path, "s.toml", space)
    with pytest.raises(ConfigError, match=None) as refused:
        prepare(config, path, 2, tmp_path / "out")
    assert named in str(refused.value), str(refused.value)
    assert not (tmp_path / "out").exists()


def test_the_command_refuses_a_bad_space_before_anything_starts(tmp_path):
    pytest.importorskip("optuna")
    config = write(tmp_path, "c.toml", BASE)
    space = write(tmp_path, "s.toml", '"env.grasp.force" = { int = [60, 300] }\n')
    out = tmp_path / "out"
    result = CliRunner().invoke(
        main, ["sweep", str(config), "--space", str(space), "--out", str(out)]
    )
    assert result.exit_code == 2
    assert "env.grasp.force = 300 is refused" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_a_folder_of_another_sweep_is_refused(tmp_path):
    config = write(tmp_path, "c.toml", BASE)
    space = write(tmp_path, "s.toml", SPACE)
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"trials": 99}))
    with pytest.raises(ConfigError, match="holds another sweep"):
        prepare(config, space, 2, out)
    (out / "sweep.json").unlink()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty and not a sweep"):
        prepare(config, space, 2, out)


def stand_in_training(config, resume, on_eval, marks, delay):
    """Trains nothing: reports a held-out success that grows with the steps, best near a
    learning rate of 1e-3, with a checkpoint before each report (resumed from the newest)."""
    run = config["run"]
    out = Path(run["out"])
    quality = max(0.0, 1.0 - abs(math.log10(config["algorithm"]["learning_rate"]) + 3.0) / 2.0)
    start = 0
    if resume is not None:
        start = int(sorted((out / "checkpoints").glob("step_*"))[-1].name.split("_")[1])
        start += run["eval_every"]
    for step in range(start, run["total_timesteps"] + 1, run["eval_every"]):
        time.sleep(delay)
        (out / "checkpoints" / f"step_{step:09d}").mkdir(parents=True, exist_ok=True)
        with open(Path(marks) / f"{Path.cwd().name}.log", "a") as f:
            f.write(f"{step}\n")
        rate = quality * step / run["total_timesteps"]
        point = {"timesteps": step, "wall_s": step / 50, "success_rate": rate}
        on_eval({**point, "successes": 0, "episodes": 1})
    return {}


def _points(marks: Path) -> dict[str, list[int]]:
    return {p.stem: [int(s) for s in p.read_text().split()] for p in sorted(marks.glob("*.log"))}


@pytest.fixture(scope="module")
def sweep_ray():
    """A local Ray of 2 CPUs; the stand-in training is sent to its workers by value."""
    if importlib.util.find_spec("ray") is None or importlib.util.find_spec("optuna") is None:
        pytest.skip("needs the cluster extra")
    from trigrasp.cluster import ray_session

    with ray_session(None, 2, "the tests") as ray:
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
        yield ray


def _stand_in(marks: Path, delay: float):
    return functools.partial(stand_in_training, marks=str(marks), delay=delay)


@pytest.mark.ray
def test_a_sweep_searches_stops_early_and_writes_its_results(sweep_ray, tmp_path):
    from trigrasp.sweep import run_sweep

    marks = tmp_path / "marks"
    marks.mkdir()
    config = write(tmp_path, "c.toml", BASE)
    space = write(tmp_path, "s.toml", SPACE)
    plan = prepare(config, space, 3, tmp_path / "out", scheduler="asha", seed=3)
    lines: list[str] = []
    result = run_sweep(plan, sweep_ray, log=lines.append, train_fn=_stand_in(marks, 0.05))
    assert result.complete
    assert len(result.rows) == 3
    statuses = {r["status"] for r in result.rows}
    assert statuses <= {"finished", "stopped early"} and "finished" in statuses
    best = max(result.rows, key=lambda r: r["best_success_rate"])
    assert result.best["trial"] == best["trial"]
    for r in result.rows:
        assert 1e-4 <= r["algorithm.learning_rate"] <= 1e-2
        assert r["algorithm.net_arch"] in ([32, 32], [64, 64])
        assert 60 <= r["env.grasp.force"] <= 200 and isinstance(r["env.grasp.force"], int)
        expected = max(0.0, 1.0 - abs(math.log10(r["algorithm.learning_rate"]) + 3.0) / 2.0)
        assert r["best_success_rate"] == pytest.approx(expected * r["timesteps"] / 400)
        assert Path(r["run_dir"], "checkpoints").is_dir()
    out = tmp_path / "out"
    with open(out / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert [row["trial"] for row in table] == [r["trial"] for r in result.rows]
    assert json.loads((out / "results.json").read_text())["best"] == result.best
    best_toml = tomllib.loads((out / "best.toml").read_text())
    assert best_toml["run"]["total_timesteps"] == 400
    assert best_toml["algorithm"]["learning_rate"] == best["algorithm.learning_rate"]
    assert best_toml["env"]["grasp"]["force"] == best["env.grasp.force"]
    assert load_config(out / "best.toml")["algorithm"]["net_arch"] == best["algorithm.net_arch"]
    for name in ("algorithm.learning_rate", "algorithm.net_arch", "env.grasp.force", "time"):
        assert (out / "plots" / f"success_vs_{name}.png").stat().st_size > 5000
    assert any("best so far" in line and "running" in line for line in lines)
    assert sum("started" in line for line in lines) == 3


@pytest.mark.ray
def test_a_trial_larger_than_the_cluster_is_refused(sweep_ray, tmp_path):
    from trigrasp.sweep import run_sweep

    config = write(tmp_path, "c.toml", BASE)
    plan = prepare(config, write(tmp_path, "s.toml", SPACE), 2, tmp_path / "out", 3)
    with pytest.raises(ConfigError, match="--cpus-per-trial = 3; the Ray cluster has 2 CPUs"):
        run_sweep(plan, sweep_ray, log=lambda _: None)
    assert not (tmp_path / "out").exists()


@pytest.mark.ray
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_sweep_resumes_where_it_stopped(sweep_ray, tmp_path, stop):
    from trigrasp._interrupt import Terminated
    from trigrasp.sweep import collect, run_sweep

    marks = tmp_path / "marks"
    marks.mkdir()
    config = write(tmp_path, "c.toml", BASE)
    space = write(tmp_path, "s.toml", SPACE)
    plan = prepare(config, space, 3, tmp_path / "out", scheduler="none")

    sent = []

    def interrupt_after_a_finished_trial(line: str) -> None:
        # As Ctrl-C would (the progress lines are written by the sweep's own process), once
        # a trial finished and another is on its way.
        points = _points(marks).values()
        on_its_way = any(1 < len(steps) < 5 for steps in points)
        if not sent and any(len(steps) == 5 for steps in points) and on_its_way:
            sent.append(line)
            os.kill(os.getpid(), stop)

    stand_in = _stand_in(marks, 0.4)
    if stop == signal.SIGINT:
        first = run_sweep(plan, sweep_ray, log=interrupt_after_a_finished_trial, train_fn=stand_in)
    else:
        # SIGTERM stops the sweep as Ctrl-C does, then ends the command (exit 143).
        with pytest.raises(Terminated):
            run_sweep(plan, sweep_ray, log=interrupt_after_a_finished_trial, train_fn=stand_in)
        first = collect(plan)
    assert not first.complete
    done = {r["trial"] for r in first.rows if r["status"] == "finished"}
    assert done and len(done) < 3
    before = _points(marks)
    again = prepare(config, space, 3, tmp_path / "out", scheduler="none")
    second = run_sweep(again, sweep_ray, log=lambda _: None, train_fn=_stand_in(marks, 0.01))
    assert second.complete
    assert [r["status"] for r in second.rows] == ["finished"] * 3
    after = _points(marks)
    assert len(after) == 3
    full = [0, 100, 200, 300, 400]
    continued = 0
    for trial, steps in after.items():
        earlier = before.get(trial, [])
        if trial.removeprefix("trial_") in done:
            # A finished trial is not run again.
            assert steps == earlier == full
            continue
        assert sorted(set(steps)) == full, (trial, steps)
        resumed = steps[len(earlier) :]
        if len(earlier) >= 2:
            # It went on from its last checkpoint: at most the evaluation in flight when
            # the sweep stopped is repeated.
            assert resumed[0] >= earlier[-2], (trial, earlier, resumed)
            continued += 1
    assert continued >= 1
    assert {r["trial"] for r in second.rows} >= done


#: The sweep of docs/benchmarks.md: a few hundred training steps per trial.
BENCH = Path(__file__).resolve().parents[2] / "benches" / "sweep"


def _sweep_command(tmp_path: Path, out: Path, trials: int) -> list[str]:
    config, space = BENCH / "train.toml", BENCH / "space.toml"
    return [
        sys.executable, "-m", "trigrasp.cli", "sweep", str(config), "--space", str(space),
        "--trials", str(trials), "--out", str(out),
    ]  # fmt: skip


@pytest.mark.torch
def test_a_two_trial_sweep_of_training_runs(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "sweep"
    done = subprocess.run(_sweep_command(tmp_path, out, 2), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr + done.stdout
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert len(rows) == 2 and all(r["evaluations"] >= 2 for r in rows)
    assert all(Path(r["run_dir"], "best", "actor.npz").is_file() for r in rows)
    assert "held-out success" in done.stdout and "best so far" in done.stdout
    assert load_config(out / "best.toml")["run"]["total_timesteps"] == 200


@pytest.mark.torch
@pytest.mark.slow
def test_an_interrupted_sweep_of_training_runs_resumes(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "sweep"
    command = _sweep_command(tmp_path, out, 3)
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert first.stdout is not None
    for line in first.stdout:
        if "finished |" in line:
            first.send_signal(signal.SIGINT)
            break
    output = first.communicate(timeout=300)[0]
    assert first.returncode == 130, output
    assert "the same command resumes it" in output
    second = subprocess.run(command, capture_output=True, text=True)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "resuming the sweep" in second.stdout
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert len(rows) == 3 and all(r["status"] == "finished" for r in rows)
