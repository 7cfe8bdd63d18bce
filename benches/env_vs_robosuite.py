"""Environment throughput: TriGrasp's native batch against robosuite's Lift, same run.

The environment's peer benchmark (docs/benchmarks.md). Our side is ``trigrasp bench env
--json`` (random actions, batch sizes 1, 4, 16, 64, thread scaling, the AsyncVectorEnv peer)
run in the project's venv; the peer is robosuite's ``Lift`` task with the IIWA arm and the
``RobotiqThreeFingerGripper`` at its default 20 Hz control (2 ms MuJoCo steps, 25 per control
step), random actions, no cameras, one process. Both report agent steps per second and
simulated seconds per wall second; the ratio per core uses our one-thread figure.

Set-up (robosuite and MuJoCo 3.3.x in their own venv)::

    python3 -m venv .venv-robosuite
    .venv-robosuite/bin/pip install 'mujoco>=3.3,<3.4' robosuite
    .venv-robosuite/bin/python benches/env_vs_robosuite.py --trigrasp .venv/bin/trigrasp
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from typing import Any

import numpy as np


def run_robosuite(steps: int, seed: int) -> dict[str, Any]:
    """Random actions in robosuite's Lift (IIWA + Robotiq 3F), one process."""
    import robosuite as suite

    env = suite.make(
        "Lift",
        robots="IIWA",
        gripper_types="RobotiqThreeFingerGripper",
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        control_freq=20,
        horizon=200,
    )
    rng = np.random.default_rng(seed)
    env.reset()
    low, high = env.action_spec
    start = time.perf_counter()
    for _ in range(steps):
        _, _, done, _ = env.step(rng.uniform(low, high))
        if done:
            env.reset()
    wall = time.perf_counter() - start
    return {
        "steps": steps,
        "steps_per_s": steps / wall,
        "control_timestep_s": env.control_timestep,
        "sim_s_per_wall_s": steps * env.control_timestep / wall,
    }


def main() -> None:
    """Run both sides and print the table and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trigrasp", default=".venv/bin/trigrasp", help="our CLI")
    parser.add_argument("--steps", type=int, default=200, help="steps per environment")
    parser.add_argument("--robosuite-steps", type=int, default=300)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    ours = json.loads(
        subprocess.run(
            [args.trigrasp, "bench", "env", "--json", "--steps", str(args.steps)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    )
    peer = run_robosuite(args.robosuite_steps, 0)
    one_thread = ours["thread_scaling"]["one_thread_steps_per_s"]
    result = {
        "trigrasp": ours,
        "robosuite_lift": peer,
        "steps_per_s_per_core_ratio": one_thread / peer["steps_per_s"],
        "one_to_all_cores_speedup": ours["thread_scaling"]["speedup"],
        "one_to_all_cores_speedup_scripted": ours.get("scripted_thread_scaling", {}).get("speedup"),
        "one_to_all_cores_bound": ours["thread_scaling"]["scheduling_bound"],
        "one_to_all_cores_speedup_pool": ours.get("pool_thread_scaling", {}).get("speedup"),
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print("TriGrasp native batch (random actions):")
    for r in ours["native"]:
        print(
            f"  N={r['num_envs']:>3}: {r['steps_per_s']:8.0f} steps/s,"
            f" {r['sim_s_per_wall_s']:7.1f} sim s / wall s"
        )
    t = ours["thread_scaling"]
    print(
        f"  N={t['num_envs']} one thread {t['one_thread_steps_per_s']:.0f} steps/s,"
        f" all cores {t['all_threads_steps_per_s']:.0f} steps/s ({t['speedup']:.2f}x;"
        f" at most {t['scheduling_bound']:.2f}x for this work)"
    )
    if "pool_thread_scaling" in ours:
        p = ours["pool_thread_scaling"]
        print(
            f"  asynchronous pool on the same actions, N={p['num_envs']} in batches of"
            f" {p['batch_size']}: one thread {p['one_thread_steps_per_s']:.0f} steps/s, all"
            f" cores {p['all_threads_steps_per_s']:.0f} steps/s ({p['speedup']:.2f}x; two"
            f" processes at once {p.get('two_processes_speedup', float('nan')):.2f}x)"
        )
    if "scripted_thread_scaling" in ours:
        s = ours["scripted_thread_scaling"]
        print(
            f"  scripted planner's actions (grasp-heavy), N={s['num_envs']} x"
            f" {s['steps_per_env']} steps, {s['grasp_attempts']} grasps: one thread"
            f" {s['one_thread_steps_per_s']:.1f} steps/s, all cores"
            f" {s['all_threads_steps_per_s']:.1f} steps/s ({s['speedup']:.2f}x;"
            f" at most {s['scheduling_bound']:.2f}x)"
        )
    print(
        f"robosuite Lift (IIWA + Robotiq 3F, 20 Hz): {peer['steps_per_s']:.1f} steps/s,"
        f" {peer['sim_s_per_wall_s']:.2f} sim s / wall s"
    )
    ratio = result["steps_per_s_per_core_ratio"]
    print(f"ratio per core (our one thread / robosuite): {ratio:.0f}x")


if __name__ == "__main__":
    main()
