"""Depth-frame cost: TriGrasp's native ray-cast camera against MuJoCo's ``mj_multiRay``.

The camera's peer benchmark (docs/benchmarks.md). Our side is ``trigrasp bench camera --json``
(256 x 256 frame of the grasp scene: table, iiwa at home with the gripper on its flange, a mug;
one thread and all cores, and perception on the frame). The peer casts the same 65,536 pinhole
rays from the same camera pose (1.02 m above the table, 40 degree field of view, looking down)
with MuJoCo's ``mj_multiRay`` on an equivalent scene: the iiwa URDF's collision geometry at the
same home joints, the table as a box, a cylinder the size of the mug's body and ten boxes the
size of the palm and phalanges at the flange. ``mj_multiRay`` runs on one thread.

Set-up (MuJoCo in its own venv; our side in the project's)::

    python3 -m venv .venv-mujoco && .venv-mujoco/bin/pip install mujoco numpy
    .venv-mujoco/bin/python benches/camera_vs_mujoco.py --trigrasp .venv/bin/trigrasp
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

REPO = Path(__file__).resolve().parent.parent
URDF = REPO / "assets" / "iiwa14" / "iiwa14.urdf"
HOME = [0.0, 0.5, 0.0, -1.4, 0.0, 1.2, 0.0]
WIDTH = HEIGHT = 256
FOV_DEG = 40.0
CAMERA = np.array([0.6, 0.0, 1.02])


def build_scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The iiwa URDF, a table box, a mug-sized cylinder and ten hand-sized boxes."""
    text = re.sub(
        r"(<robot[^>]*>)",
        r'\1<mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>',
        URDF.read_text(),
        count=1,
    )
    spec = mujoco.MjSpec.from_string(text)
    world = spec.worldbody
    table = world.add_geom()
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size = [0.6, 0.6, 0.025]
    table.pos = [0.6, 0.0, -0.025]
    mug = world.add_geom()
    mug.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    mug.size = [0.04, 0.05, 0]
    mug.pos = [0.45, 0.2, 0.05]
    flange = next(b for b in spec.bodies if b.name.endswith("link_7"))
    for k in range(10):
        g = flange.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [0.07, 0.038, 0.06] if k == 0 else [0.009, 0.025, 0.016]
        g.pos = [0.0, 0.0, 0.1 + 0.02 * k]
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[: len(HOME)] = HOME
    mujoco.mj_forward(model, data)
    return model, data


def ray_directions() -> np.ndarray:
    """Unit rays of the pinhole camera looking down (x right, y down the image)."""
    f = (WIDTH / 2) / math.tan(math.radians(FOV_DEG) / 2)
    u = (np.arange(WIDTH) + 0.5 - WIDTH / 2) / f
    v = (np.arange(HEIGHT) + 0.5 - HEIGHT / 2) / f
    uu, vv = np.meshgrid(u, v)
    # Camera x = world x, camera y (down the image) = world -y, optical axis = world -z.
    d = np.stack([uu, -vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def run_mujoco(frames: int) -> dict[str, Any]:
    """Time ``mj_multiRay`` for ``frames`` full frames."""
    model, data = build_scene()
    vec = ray_directions().reshape(-1).copy()
    n = WIDTH * HEIGHT
    geomid = np.zeros(n, dtype=np.int32)
    dist = np.zeros(n)
    mujoco.mj_multiRay(model, data, CAMERA, vec, None, True, -1, geomid, dist, None, n, 3.0)
    start = time.perf_counter()
    for _ in range(frames):
        mujoco.mj_multiRay(model, data, CAMERA, vec, None, True, -1, geomid, dist, None, n, 3.0)
    wall = time.perf_counter() - start
    return {
        "frames": frames,
        "ms_per_frame": wall / frames * 1e3,
        "geoms": int(model.ngeom),
        "hit_fraction": float((geomid >= 0).mean()),
        "version": mujoco.__version__,
    }


def main() -> None:
    """Both sides in one run; print the table and the ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trigrasp", default=".venv/bin/trigrasp", help="our CLI")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    ours = json.loads(
        subprocess.run(
            [args.trigrasp, "bench", "camera", "--json", "--frames", str(args.frames)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    )
    theirs = run_mujoco(args.frames)
    result = {
        "trigrasp": ours,
        "mujoco_multiray": theirs,
        "mujoco_over_ours_one_thread": theirs["ms_per_frame"] / ours["render_one_thread_ms"],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"TriGrasp {ours['colliders']} colliders: {ours['render_one_thread_ms']:.2f} ms per frame"
        f" on one thread, {ours['render_all_cores_ms']:.2f} ms on {ours['threads']} threads;"
        f" frame + perception {ours['frame_and_perception_ms']:.2f} ms"
    )
    print(
        f"MuJoCo {theirs['version']} mj_multiRay, {theirs['geoms']} geoms, one thread:"
        f" {theirs['ms_per_frame']:.2f} ms per 256 x 256 frame"
        f" ({100 * theirs['hit_fraction']:.0f} % of rays hit)"
    )
    print(f"MuJoCo / TriGrasp, one thread each: {result['mujoco_over_ours_one_thread']:.1f}x")


if __name__ == "__main__":
    main()
