"""Loading a folder of user meshes as task objects: cold and warm decomposition cache.

Writes ``--meshes`` closed meshes of about 500 triangles (UV ellipsoids, 12 rings x 22
segments = 484 triangles, each of its own size so that each is its own cache entry) into a
fresh folder, then builds a native batch of one environment over ``{"dir": FOLDER,
"fit_extent": ...}`` twice: with an empty decomposition cache (every mesh loaded, hashed,
decomposed by V-HACD in parallel, stored) and again with the cache filled (loaded, hashed,
read back). The time is the batch's construction, which is the loading of its objects
(``TaskModels::load``) and a few milliseconds of environment set-up. Both in the same run::

    .venv/bin/python benches/object_folder_load.py --meshes 100 --json

The meshes and the cache go to a temporary folder, removed afterwards.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path


def ellipsoid_obj(path: Path, a: float, b: float, c: float, rings: int = 12, segs: int = 22) -> int:
    """Writes a closed UV ellipsoid (semi-axes a, b, c in m) as OBJ; returns its triangles."""
    verts = [(0.0, 0.0, c)]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segs):
            phi = 2 * math.pi * j / segs
            verts.append(
                (
                    a * math.sin(theta) * math.cos(phi),
                    b * math.sin(theta) * math.sin(phi),
                    c * math.cos(theta),
                )
            )
    verts.append((0.0, 0.0, -c))
    bottom = len(verts)
    faces = []
    ring = lambda i, j: 2 + (i - 1) * segs + j % segs  # noqa: E731 (1-based OBJ index)
    for j in range(segs):
        faces.append((1, ring(1, j), ring(1, j + 1)))
        faces.append((bottom, ring(rings - 1, j + 1), ring(rings - 1, j)))
    for i in range(1, rings - 1):
        for j in range(segs):
            p, q, r, s = ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)
            faces += [(p, s, r), (p, r, q)]
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"f {p} {q} {r}" for p, q, r in faces]
    path.write_text("\n".join(lines) + "\n")
    return len(faces)


def main() -> None:
    """Writes the meshes, times the cold and the warm load, prints the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=100)
    parser.add_argument("--fit", type=float, default=0.08, help="fit_extent of the entry, m")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "meshes"
        folder.mkdir()
        triangles = [
            ellipsoid_obj(
                folder / f"obj_{k:03d}.obj",
                0.020 + 0.0001 * k,
                0.025 + 0.00007 * k,
                0.030 + 0.00005 * k,
            )
            for k in range(args.meshes)
        ]
        # The cache location is read when the objects load: set it before the import.
        os.environ["TRIGRASP_CACHE_DIR"] = str(Path(tmp) / "cache")
        from trigrasp import _native

        config = json.dumps({"objects": [{"dir": str(folder), "fit_extent": args.fit}]})
        times = []
        for _ in ("cold", "warm"):
            start = time.perf_counter()
            batch = _native.GraspBatch(config, 1, 0, "same_step", 0)
            times.append(time.perf_counter() - start)
            names = batch.object_names
            batch.close()
        result = {
            "meshes": args.meshes,
            "triangles_per_mesh": sorted(set(triangles)),
            "objects": len(names),
            "cold_s": times[0],
            "warm_s": times[1],
            "cold_ms_per_mesh": 1000 * times[0] / args.meshes,
            "warm_ms_per_mesh": 1000 * times[1] / args.meshes,
            "cpus": os.cpu_count(),
            "machine": platform.processor() or platform.machine(),
        }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(
            f"{result['objects']} objects of {result['triangles_per_mesh']} triangles:"
            f" cold cache {result['cold_s']:.2f} s ({result['cold_ms_per_mesh']:.1f} ms each),"
            f" warm cache {result['warm_s']:.2f} s ({result['warm_ms_per_mesh']:.1f} ms each),"
            f" {result['cpus']} CPUs"
        )


if __name__ == "__main__":
    main()
