"""Physics cost: TriGrasp (Rapier) side by side with MuJoCo, one thread, same run.

The physics' peer benchmark (docs/benchmarks.md), at a 2 ms step:

- the arm scene: the iiwa 14 multibody from ``assets/iiwa14/iiwa14.urdf``, every joint driven
  to ``home_i + 0.3 sin((0.5 + 0.1 i) t)``;
- the grasp scene (the full scene of the grasping task): the iiwa with the Robotiq 3F of
  ``assets/robotiq3f/robotiq3f.urdf`` on its flange (the same mount transform), a 0.4 x 0.4 m
  table, the 60 mm wooden cube (0.151 kg) at (0.6, 0); the fingers close on the cube, squeeze
  0.2 s, the arm lifts 0.10 m in 1 s and holds. Our side runs the gripper state machine and the
  IK along the lift (``grasp_tools::benchmark::physics::GraspScene``); MuJoCo replays the same
  script: the arm joints from our report (start and top of the lift, interpolated in joint
  space over the same second), the finger joints ramped to their closing limits over our
  measured closing time with position actuators at our finger gains and half-force torque
  limits, each finger held 0.05 rad past its first touch of the cube, the scissor held. Both
  run the same number of steps; MuJoCo's time is that of ``mj_step`` alone (the script's Python
  is not counted);
- the grasp attempt (the goal's unit, ``grasp_attempt_ratio``): the same scene through the
  task's grasp, close while the hand follows the fingers down, squeeze 0.2 s, lift 0.15 m at
  0.2 m/s, hold 2 s (``grasp_tools::benchmark::physics::time_grasp_attempt``, median of 5).
  Ours reaches the verdict with less work (free-air steps on cheap solver settings, the hold
  ended once the cube is at rest in the hand: ``sim::grasp::QuasiStatic``); MuJoCo steps the
  whole script: the arm from our start joints to our lift's start over our closing steps,
  still through the squeeze, to the top in equal steps over the lift, still through the hold,
  the fingers as above; the median of ``--attempts`` runs of ``mj_step`` time. The ratio is our
  seconds per attempt (kinematic arm, as the task) over MuJoCo's.

Set-up (MuJoCo lives in its own venv; our side is the installed ``trigrasp`` package)::

    python3 -m venv .venv-mujoco && .venv-mujoco/bin/pip install mujoco numpy
    .venv-mujoco/bin/python benches/physics_vs_mujoco.py --trigrasp-python .venv/bin/python

``--trigrasp-python`` runs our side (``trigrasp._native.bench_physics``) in that
interpreter through a subprocess, in the same run; without it ``trigrasp`` must be importable
here (``.venv-mujoco/bin/pip install .`` builds the wheel into the MuJoCo venv).

MuJoCo model: the URDFs are loaded in memory with ``<compiler discardvisual="true"
fusestatic="false"/>`` added, timestep 0.002 s, gravity compensation on every arm body (as our
drive), one position actuator per joint with our drive's stiffness as ``kp``, its damping as
``kv`` and its torque limits as force range. MuJoCo's position actuator has no velocity
feed-forward, so its damping term acts on ``-qd`` where ours acts on ``qd* - qd``; the cost per
step is what is compared, not the tracking. Solver: MuJoCo defaults (Newton, up to 100
iterations, one step per step, default contacts between non-adjacent links, pyramidal cones,
condim 3) except the integrator: implicitfast, as Euler lets the stiff wrist drives drift
0.1 rad. Friction 1.0 on finger and cube geoms (MuJoCo takes the larger of a pair; Rapier
averages our pad 1.5 and the wood 0.5 to the same 1.0).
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
GRIPPER_URDF = REPO / "assets" / "robotiq3f" / "robotiq3f.urdf"
# Grasp scene (crates/grasp-tools/src/benchmark/physics.rs, grasp-core's sim/gripper_body.rs).
CUBE_XY = (0.6, 0.0)
CUBE_SIZE_M = 0.060
CUBE_MASS_KG = 0.151
FRICTION = 1.0
MOUNT_IN_PALM_Y_M = -0.055
FINGER_STIFFNESS = 20.0
FINGER_DAMPING = 0.2
SCISSOR_STIFFNESS = 50.0
SCISSOR_DAMPING = 0.5
SQUEEZE_STEPS = 100
LIFT_STEPS = 500
SQUEEZE_RAD = 0.05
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
    " 'report': n.bench_physics(steps)}))\n"
)


def run_ours(steps: int, trigrasp_python: str | None) -> tuple[list[float], dict[str, Any]]:
    """Time our arm scene; return the home joints and ``bench_physics``'s report."""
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
    return home, native.bench_physics(steps)


def urdf_spec(path: Path) -> mujoco.MjSpec:
    """A URDF as a MuJoCo spec, visuals dropped, fixed links kept as bodies."""
    text = re.sub(
        r"(<robot[^>]*>)",
        r'\1<mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>',
        path.read_text(),
        count=1,
    )
    return mujoco.MjSpec.from_string(text)


def _position_actuator(
    spec: mujoco.MjSpec, joint: str, kp: float, kv: float, torque: float
) -> None:
    act = spec.add_actuator()
    act.name = f"pos_{joint}"
    act.target = joint
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_position(kp=kp, kv=kv)
    act.forcelimited = True
    act.forcerange = [-torque, torque]


def arm_spec() -> mujoco.MjSpec:
    """The iiwa URDF with gravity compensation and position actuators."""
    spec = urdf_spec(URDF)
    spec.option.timestep = TIMESTEP_S
    # Euler drifts 0.1 rad on the light wrist joints with these gains; implicitfast tracks.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for i, name in enumerate(JOINTS):
        _position_actuator(spec, name, STIFFNESS[i], DAMPING[i], MAX_TORQUE[i])
    return spec


def build_mujoco_model() -> mujoco.MjModel:
    """The arm scene's model."""
    return arm_spec().compile()


def build_grasp_scene(finger_torques: list[float]) -> tuple[mujoco.MjModel, list[str]]:
    """Build the grasp scene: arm, gripper on the flange, table and free cube.

    Returns the model and the gripper joint names in actuator order (after the 7 arm ones).
    """
    spec = arm_spec()
    gripper = urdf_spec(GRIPPER_URDF)
    for body in gripper.bodies:
        if body.name != "world":
            body.gravcomp = 0.0
    # Palm in the flange frame: the inverse of the mount's pose in the palm (y -55 mm,
    # rotated -90 degrees about x), i.e. +90 degrees about x and the palm 55 mm further out.
    half = math.sqrt(0.5)
    frame = spec.body("iiwa_link_flange").add_frame()
    frame.quat = [half, half, 0.0, 0.0]
    frame.pos = [0.0, 0.0, -MOUNT_IN_PALM_Y_M]
    spec.attach(gripper, prefix="g_", frame=frame)
    table = spec.worldbody.add_geom()
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size = [0.2, 0.2, 0.025]
    table.pos = [CUBE_XY[0], CUBE_XY[1], -0.025]
    cube = spec.worldbody.add_body()
    cube.name = "cube"
    cube.pos = [CUBE_XY[0], CUBE_XY[1], CUBE_SIZE_M / 2]
    cube.add_freejoint()
    geom = cube.add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.size = [CUBE_SIZE_M / 2] * 3
    geom.mass = CUBE_MASS_KG
    geom.friction = [FRICTION, 0.005, 0.0001]
    fingers = []
    for joint in spec.joints:
        name = joint.name
        if name.startswith("g_") and "joint_" in name:
            fingers.append(name)
            link = int(name[-1]) - 1
            _position_actuator(spec, name, FINGER_STIFFNESS, FINGER_DAMPING, finger_torques[link])
        elif name.startswith("g_palm_finger"):
            fingers.append(name)
            _position_actuator(spec, name, SCISSOR_STIFFNESS, SCISSOR_DAMPING, 1.0)
    # Robot geoms (bit 2) touch the table and the cube (bit 1) but not each other, as our
    # collision groups and the gripper multibody's disabled self-contacts do.
    for g in spec.geoms:
        if g.parent.name in ("world", "cube"):
            g.contype, g.conaffinity = 1, 3
        else:
            g.contype, g.conaffinity = 2, 1
        if g.parent.name.startswith("g_"):
            g.friction = [FRICTION, 0.005, 0.0001]
    return spec.compile(), fingers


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


class _GraspScript:
    """The gripper side of our grasp script replayed in MuJoCo's grasp scene.

    The close of the state machine, per finger: each finger ramps towards its closing limit at
    our measured closing rate until it touches the cube, then holds a squeeze just past the
    contact.
    """

    def __init__(self, ours: dict[str, Any]) -> None:
        self.model, self.fingers = build_grasp_scene(list(ours["finger_torques_n_m"]))
        model = self.model
        self.arm_q = [model.joint(name).qposadr[0] for name in JOINTS]
        self.cube = model.body("cube").id
        self.cube_geom = int(model.body_geomadr[self.cube])
        # Gripper joint -> finger (0 A, 1 B, 2 C; scissors: -1) and finger of each geom.
        self.finger_of_joint = np.array(
            [-1 if "palm_finger" in n else "abc".index(n[len("g_finger_")]) for n in self.fingers]
        )
        self.finger_of_geom = np.full(model.ngeom, -1)
        for g in range(model.ngeom):
            name = model.body(int(model.geom_bodyid[g])).name
            if name.startswith("g_finger_") and "_link_" in name:
                self.finger_of_geom[g] = "abc".index(name[len("g_finger_")])
        self.qadr = np.array([model.joint(n).qposadr[0] for n in self.fingers])
        self.closing = np.array(
            [
                0.0 if f < 0 else float(model.joint(n).range[1])
                for n, f in zip(self.fingers, self.finger_of_joint, strict=True)
            ]
        )

    def run(
        self, start: np.ndarray, arm_targets: np.ndarray, close_steps: int, lift_start: int
    ) -> dict[str, Any]:
        """Step the script once from a fresh state; time ``mj_step`` alone.

        The arm follows ``arm_targets`` (one row per step), the fingers close from the first
        step at the rate of ``close_steps``; the cube's rise is measured from ``lift_start``.
        """
        model = self.model
        data = mujoco.MjData(model)
        data.qpos[self.arm_q] = start
        mujoco.mj_forward(model, data)
        z0 = float(data.xpos[self.cube][2])
        z_lift = z0
        grip = np.zeros(len(self.fingers))
        stopped = np.zeros(3, dtype=bool)
        ctrl = data.ctrl
        step = mujoco.mj_step
        contacts = 0
        elapsed = 0.0
        finger_of_joint, finger_of_geom = self.finger_of_joint, self.finger_of_geom
        closing, rate = self.closing, self.closing / max(close_steps, 1)
        for i in range(len(arm_targets)):
            if i == lift_start:
                z_lift = float(data.xpos[self.cube][2])
            moving = (finger_of_joint >= 0) & ~stopped[np.maximum(finger_of_joint, 0)]
            grip[moving] = np.minimum(grip[moving] + rate[moving], closing[moving])
            ctrl[:7] = arm_targets[i]
            ctrl[7:] = grip
            t0 = time.perf_counter()
            step(model, data)
            elapsed += time.perf_counter() - t0
            contacts += data.ncon
            for c in data.contact[: data.ncon]:
                g1, g2 = int(c.geom1), int(c.geom2)
                other = g2 if g1 == self.cube_geom else g1 if g2 == self.cube_geom else -1
                if other >= 0 and finger_of_geom[other] >= 0 and not stopped[finger_of_geom[other]]:
                    f = finger_of_geom[other]
                    stopped[f] = True
                    joints = finger_of_joint == f
                    grip[joints] = data.qpos[self.qadr[joints]] + SQUEEZE_RAD
        steps = len(arm_targets)
        return {
            "steps": steps,
            "seconds": elapsed,
            "us_per_step": elapsed / steps * 1e6,
            "mean_contacts": contacts / steps,
            "object_lift_m": float(data.xpos[self.cube][2]) - z_lift,
            "squeezed_up_m": z_lift - z0,
            "finite": bool(np.all(np.isfinite(data.qpos))),
        }


def run_mujoco_grasp(ours: dict[str, Any]) -> dict[str, Any]:
    """Time MuJoCo on the grasp scene, scripted as our run of it.

    ``ours`` is one entry of the report's ``grasp_scene``: same steps, closing time, lift, hold.
    """
    script = _GraspScript(ours)
    start = np.asarray(ours["start_joints"])
    top = np.asarray(ours["top_joints"])
    steps = int(ours["steps"])
    close_steps = max(int(ours["close_steps"]), 1)
    lift_start = close_steps + SQUEEZE_STEPS
    k = np.arange(steps)
    lift = np.clip((k + 1 - lift_start) / LIFT_STEPS, 0.0, 1.0)[:, None]
    arm_targets = start[None, :] + lift * (top - start)[None, :]
    r = script.run(start, arm_targets, close_steps, lift_start)
    us = r["us_per_step"]
    return {
        "mode": "dynamic",
        "steps": steps,
        "us_per_step": us,
        "steps_per_second": 1e6 / us,
        "real_time_factor": TIMESTEP_S / (us * 1e-6),
        "mean_contacts": r["mean_contacts"],
        "object_lift_m": r["object_lift_m"],
        "squeezed_up_m": r["squeezed_up_m"],
        "finite": r["finite"],
    }


def attempt_arm_targets(attempt: dict[str, Any]) -> np.ndarray:
    """Arm joints of every step of our grasp attempt's script, shape (steps, 7).

    From the start to the start of the lift over the close (the hand follows the fingers down),
    still through the squeeze, to the top over the lift in equal steps, still through the hold.
    """
    start = np.asarray(attempt["start_joints"])
    lift0 = np.asarray(attempt["lift_joints"])
    top = np.asarray(attempt["top_joints"])
    close, squeeze = int(attempt["close_steps"]), int(attempt["squeeze_steps"])
    lift, hold = int(attempt["lift_steps"]), int(attempt["hold_steps"])
    rows = []
    for i in range(close):
        rows.append(start + (i + 1) / max(close, 1) * (lift0 - start))
    rows.extend([lift0] * squeeze)
    for i in range(lift):
        rows.append(lift0 + (i + 1) / max(lift, 1) * (top - lift0))
    rows.extend([top] * hold)
    return np.asarray(rows)


def run_mujoco_attempt(attempt: dict[str, Any], repeats: int) -> dict[str, Any]:
    """Time MuJoCo on our grasp attempt's whole script, step by step.

    ``repeats`` runs, each from a fresh state; the median time.
    """
    script = _GraspScript(attempt)
    targets = attempt_arm_targets(attempt)
    lift_start = int(attempt["close_steps"]) + int(attempt["squeeze_steps"])
    runs = [
        script.run(
            np.asarray(attempt["start_joints"]),
            targets,
            max(int(attempt["close_steps"]), 1),
            lift_start,
        )
        for _ in range(max(repeats, 1))
    ]
    times = sorted(r["seconds"] for r in runs)
    last = runs[-1]
    return {
        "mode": "dynamic",
        "attempts": len(runs),
        "steps": last["steps"],
        "seconds": times[len(times) // 2],
        "seconds_range": [times[0], times[-1]],
        "us_per_step": times[len(times) // 2] / last["steps"] * 1e6,
        "mean_contacts": last["mean_contacts"],
        "object_lift_m": last["object_lift_m"],
        "squeezed_up_m": last["squeezed_up_m"],
        "finite": all(r["finite"] for r in runs),
    }


def main(argv: list[str] | None = None) -> int:
    """Run both engines and print the comparison (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps timed per engine")
    parser.add_argument("--warmup", type=int, default=500, help="MuJoCo warm-up steps")
    parser.add_argument(
        "--trigrasp-python", default=None, help="interpreter with trigrasp installed"
    )
    parser.add_argument(
        "--attempts", type=int, default=5, help="MuJoCo runs of the grasp attempt's script"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    # Our side refuses the same range; saying so here names the flag instead of a traceback.
    if not 1 <= args.steps <= 10_000_000:
        parser.error(f"--steps {args.steps}: allowed 1 to 10000000")
    if not 0 <= args.warmup <= 10_000_000:
        parser.error(f"--warmup {args.warmup}: allowed 0 to 10000000")
    if not 1 <= args.attempts <= 1000:
        parser.error(f"--attempts {args.attempts}: allowed 1 to 1000")

    home, ours = run_ours(args.steps, args.trigrasp_python)
    theirs = run_mujoco(home, args.steps, args.warmup)
    by_mode = {m["mode"]: m for m in ours["modes"]}
    ratio = by_mode["dynamic"]["us_per_step"] / theirs["us_per_step"]
    grasp_ours = {g["mode"]: g for g in ours.get("grasp_scene", [])}
    grasp_theirs = run_mujoco_grasp(grasp_ours["kinematic"])
    grasp_ratios = {
        mode: g["us_per_step"] / grasp_theirs["us_per_step"] for mode, g in grasp_ours.items()
    }
    attempt_ours = {a["mode"]: a for a in ours.get("grasp_attempt", [])}
    attempt_theirs = run_mujoco_attempt(attempt_ours["kinematic"], args.attempts)
    attempt_ratios = {
        mode: a["seconds"] / attempt_theirs["seconds"] for mode, a in attempt_ours.items()
    }
    result = {
        "scenes": "arm (iiwa 14 URDF) and grasp (arm + Robotiq 3F + table + 60 mm cube)",
        "timestep_s": TIMESTEP_S,
        "steps": args.steps,
        "trigrasp": {
            **ours,
            "solver": {
                "engine": "rapier (TGS-soft)",
                "substeps": ours.get("substeps"),
                "pgs_iterations": ours.get("pgs_iterations"),
                "stabilization_iterations": ours.get("stabilization_iterations"),
            },
        },
        "mujoco": theirs,
        "ratio_ours_over_mujoco_dynamic": ratio,
        "mujoco_grasp_scene": grasp_theirs,
        "grasp_ratio_ours_over_mujoco": grasp_ratios,
        "mujoco_grasp_attempt": attempt_theirs,
        "grasp_attempt_ratios": attempt_ratios,
        # The goal's figure: our seconds per grasp attempt (kinematic arm, as the task) over
        # MuJoCo's for the whole script, same run.
        "grasp_attempt_ratio": attempt_ratios["kinematic"],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"Arm scene, dt {TIMESTEP_S} s, one thread")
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
    pgs, stabilization = ours.get("pgs_iterations"), ours.get("stabilization_iterations")
    print(
        f"trigrasp: rapier, {ours.get('substeps')} substeps per step "
        f"(pgs {pgs}, stabilization {stabilization}); "
        f"mujoco {s['version']}: {s['solver']} up to {s['max_iterations']} iterations, "
        f"{s['integrator']}, 1 step per step, mean contacts {theirs['mean_contacts']:.2f}"
    )
    print(f"ratio ours/MuJoCo time per step (dynamic): {ratio:.2f}")
    print(f"\nGrasp scene (arm + gripper + table + cube), {grasp_theirs['steps']} steps")
    print(f"{'engine / arm mode':<28}{'us/step':>10}{'RTF':>9}{'lift m':>9}{'squeeze-up m':>14}")
    for mode, g in grasp_ours.items():
        name = f"trigrasp {mode}"
        print(
            f"{name:<28}{g['us_per_step']:>10.1f}{g['real_time_factor']:>9.1f}"
            f"{g['object_lift_m']:>9.3f}{g['squeezed_up_m']:>14.3f}"
        )
    g = grasp_theirs
    print(
        f"{'mujoco dynamic':<28}{g['us_per_step']:>10.1f}{g['real_time_factor']:>9.1f}"
        f"{g['object_lift_m']:>9.3f}{g['squeezed_up_m']:>14.3f}"
        f"  (mean contacts {g['mean_contacts']:.1f})"
    )
    for mode, r in grasp_ratios.items():
        print(f"ratio ours ({mode} arm) / MuJoCo time per step: {r:.2f}")
    t = attempt_theirs
    print(
        f"\nGrasp attempt (close, squeeze 0.2 s, 0.15 m lift at 0.2 m/s, 2 s hold):"
        f" MuJoCo runs the whole script, {t['steps']} steps, median of {t['attempts']}"
    )
    print(f"{'engine / arm mode':<28}{'ms':>9}{'steps run':>11}{'lift m':>9}")
    for mode, a in attempt_ours.items():
        print(
            f"{'trigrasp ' + mode:<28}{a['seconds'] * 1e3:>9.1f}{a['physics_steps']:>11}"
            f"{a['lifted_m']:>9.3f}"
        )
    print(
        f"{'mujoco dynamic':<28}{t['seconds'] * 1e3:>9.1f}{t['steps']:>11}"
        f"{t['object_lift_m']:>9.3f}"
    )
    for mode, r in attempt_ratios.items():
        print(f"grasp attempt ratio ours ({mode} arm) / MuJoCo: {r:.2f}")
    if not (
        math.isfinite(theirs["final_tracking_error_rad"])
        and grasp_theirs["finite"]
        and attempt_theirs["finite"]
    ):
        print("warning: MuJoCo state is not finite", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
