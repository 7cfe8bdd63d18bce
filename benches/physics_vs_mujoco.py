"""Physics cost of the arm scene: TriGrasp (Rapier) side by side with MuJoCo, one thread.

Issue 3's benchmark, ARM SCENE ONLY: the iiwa 14 multibody from ``assets/iiwa14/iiwa14.urdf``
at a 2 ms step, every joint driven to ``home_i + 0.3 sin((0.5 + 0.1 i) t)``. The gripper and
object scene comparison is future work.

Set-up (MuJoCo lives in its own venv; our side is the installed ``trigrasp`` package)::

    python3 -m venv .venv-mujoco && .venv-mujoco/bin/pip install mujoco numpy
    .venv-mujoco/bin/python benches/physics_vs_mujoco.py --trigrasp-python .venv/bin/python

``--trigrasp-python`` runs our side (``trigrasp._native.bench_physics_json``) in that
interpreter through a subprocess, in the same run; without it ``trigrasp`` must be importable
here (``.venv-mujoco/bin/pip install .`` builds the wheel into the MuJoCo venv).

MuJoCo model: the URDF is loaded in memory with ``<compiler discardvisual="true"
fusestatic="false"/>`` added, timestep 0.002 s, gravity compensation on every arm body (as our
drive), one position actuator per joint with our drive's stiffness as ``kp``, its damping as
``kv`` and its torque limits as force range. MuJoCo's position actuator has no velocity
feed-forward, so its damping term acts on ``-qd`` where ours acts on ``qd* - qd``; the cost per
step is what is compared, not the tracking. Solver: MuJoCo defaults (Newton, up to 100
iterations, one step per step, default contacts between non-adjacent links) except the
integrator: implicitfast, as Euler lets the stiff wrist drives drift 0.1 rad.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

REPO = Path(__file__).resolve().parent.parent
URDF = REPO / "assets" / "iiwa14" / "iiwa14.urdf"
TIMESTEP_S = 0.002
JOINTS = [f"iiwa_joint_{i}" for i in range(1, 8)]
# Our ArmDriveConfig defaults (crates/grasp-core/src/sim/config.rs).
STIFFNESS = [2.0e4, 2.0e4, 1.0e4, 1.0e4, 5.0e3, 2.0e3, 2.0e3]
DAMPING = [4.0e2, 4.0e2, 2.0e2, 2.0e2, 1.0e2, 4.0e1, 4.0e1]
MAX_TORQUE = [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]

_OURS_SNIPPET = (
    "import json, trigrasp._native as n, trigrasp.kinematics as k, sys\n"
    "steps = int(sys.argv[1])\n"
    "print(json.dumps({'home': [float(x) for x in k.Arm().home()],"
    " 'report': json.loads(n.bench_physics_json(steps))}))\n"
)


def run_ours(steps: int, trigrasp_python: str | None) -> tuple[list[float], dict[str, Any]]:
    """Time our arm scene; return the home joints and ``bench_physics_json``'s report."""
    if trigrasp_python:
        out = subprocess.run(
            [trigrasp_python, "-c", _OURS_SNIPPET, str(steps)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        data = json.loads(out.strip().splitlines()[-1])
        return data["home"], data["report"]
    import trigrasp._native as native
    from trigrasp import kinematics

    home = [float(x) for x in kinematics.Arm().home()]
    return home, json.loads(native.bench_physics_json(steps))


def build_mujoco_model() -> mujoco.MjModel:
    """Load the iiwa URDF into MuJoCo and add gravity compensation and position actuators."""
    text = URDF.read_text()
    text = re.sub(
        r"(<robot[^>]*>)",
        r'\1<mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>',
        text,
        count=1,
    )
    spec = mujoco.MjSpec.from_string(text)
    spec.option.timestep = TIMESTEP_S
    # Euler drifts 0.1 rad on the light wrist joints with these gains; implicitfast tracks.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for i, name in enumerate(JOINTS):
        act = spec.add_actuator()
        act.name = f"pos_{name}"
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=STIFFNESS[i], kv=DAMPING[i])
        act.forcelimited = True
        act.forcerange = [-MAX_TORQUE[i], MAX_TORQUE[i]]
    return spec.compile()


def targets(home: list[float], steps: int) -> np.ndarray:
    """Joint targets of steps 1..steps, shape (steps, 7), as our ``ArmScene::step``."""
    t = np.arange(1, steps + 1)[:, None] * TIMESTEP_S
    w = 0.5 + 0.1 * np.arange(7)[None, :]
    return np.asarray(home)[None, :] + 0.3 * np.sin(w * t)


def run_mujoco(home: list[float], steps: int, warmup: int) -> dict[str, Any]:
    """Time MuJoCo on the arm scene: set the targets, ``mj_step``; targets precomputed."""
    model = build_mujoco_model()
    data = mujoco.MjData(model)
    data.qpos[:] = home
    data.ctrl[:] = home
    mujoco.mj_forward(model, data)
    for _ in range(warmup):
        mujoco.mj_step(model, data)
    data.qpos[:] = home
    data.qvel[:] = 0.0
    data.time = 0.0
    q_ref = targets(home, steps)
    ctrl = data.ctrl
    step = mujoco.mj_step
    contacts = 0
    start = time.perf_counter()
    for k in range(steps):
        ctrl[:] = q_ref[k]
        step(model, data)
        contacts += data.ncon
    elapsed = time.perf_counter() - start
    rmse = float(np.sqrt(np.mean((data.qpos - q_ref[-1]) ** 2)))
    us = elapsed / steps * 1e6
    return {
        "mode": "dynamic",
        "us_per_step": us,
        "steps_per_second": 1e6 / us,
        "real_time_factor": TIMESTEP_S / (us * 1e-6),
        "mean_contacts": contacts / steps,
        "final_tracking_error_rad": rmse,
        "solver": {
            "version": mujoco.__version__,
            "solver": mujoco.mjtSolver(model.opt.solver).name,
            "max_iterations": int(model.opt.iterations),
            "integrator": mujoco.mjtIntegrator(model.opt.integrator).name,
            "substeps": 1,
            "threads": 1,
        },
    }


def main(argv: list[str] | None = None) -> int:
    """Run both engines and print the comparison (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps timed per engine")
    parser.add_argument("--warmup", type=int, default=500, help="MuJoCo warm-up steps")
    parser.add_argument(
        "--trigrasp-python", default=None, help="interpreter with trigrasp installed"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    home, ours = run_ours(args.steps, args.trigrasp_python)
    theirs = run_mujoco(home, args.steps, args.warmup)
    by_mode = {m["mode"]: m for m in ours["modes"]}
    ratio = by_mode["dynamic"]["us_per_step"] / theirs["us_per_step"]
    result = {
        "scene": "arm only (iiwa 14 URDF, no gripper, no object; that comparison is future work)",
        "timestep_s": TIMESTEP_S,
        "steps": args.steps,
        "trigrasp": {
            **ours,
            "solver": {
                "engine": "rapier (TGS-soft)",
                "substeps": ours.get("substeps"),
                "note": "PhysicsConfig defaults: substeps 8, pgs_iterations 2, stabilization 1",
            },
        },
        "mujoco": theirs,
        "ratio_ours_over_mujoco_dynamic": ratio,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"Arm scene only (gripper + object scene: future work), dt {TIMESTEP_S} s, one thread")
    print(f"{'engine / mode':<28}{'us/step':>10}{'steps/s':>12}{'RTF':>9}")
    for m in ours["modes"]:
        name = f"trigrasp {m['mode']}"
        print(
            f"{name:<28}{m['us_per_step']:>10.1f}{m['steps_per_second']:>12.0f}"
            f"{m['real_time_factor']:>9.1f}"
        )
    print(
        f"{'mujoco dynamic':<28}{theirs['us_per_step']:>10.1f}"
        f"{theirs['steps_per_second']:>12.0f}{theirs['real_time_factor']:>9.1f}"
    )
    s = theirs["solver"]
    print(
        f"trigrasp: rapier, {ours.get('substeps')} substeps per step (pgs 2, stabilization 1); "
        f"mujoco {s['version']}: {s['solver']} up to {s['max_iterations']} iterations, "
        f"{s['integrator']}, 1 step per step, mean contacts {theirs['mean_contacts']:.2f}"
    )
    print(f"ratio ours/MuJoCo time per step (dynamic): {ratio:.2f}")
    if not math.isfinite(theirs["final_tracking_error_rad"]):
        print("warning: MuJoCo state is not finite", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
