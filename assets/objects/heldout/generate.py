"""Writes the held-out mesh objects (OBJ, metres, z up, resting on z = 0).

Never used in training: they stand for the "unknown meshes" of the evaluation. Two are
surfaces of revolution with concave waists (vase, pear), two are non-convex extrusions (a
five-point star, a C-shaped crescent), so the V-HACD decomposition has real work to do.
Run `python3 assets/objects/heldout/generate.py` to regenerate; the files are checked in.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).parent


def revolve(profile: list[tuple[float, float]], segments: int = 32):
    """Closed surface of revolution; profile (r, z) from the bottom pole to the top pole."""
    verts: list[tuple[float, float, float]] = []
    rings: list[list[int]] = []
    for r, z in profile:
        if r == 0.0:
            verts.append((0.0, 0.0, z))
            rings.append([len(verts) - 1] * segments)
        else:
            ring = []
            for k in range(segments):
                a = 2 * math.pi * k / segments
                verts.append((r * math.cos(a), r * math.sin(a), z))
                ring.append(len(verts) - 1)
            rings.append(ring)
    faces = []
    for lo, hi in zip(rings, rings[1:]):
        for k in range(segments):
            a, b = lo[k], lo[(k + 1) % segments]
            c, d = hi[(k + 1) % segments], hi[k]
            # Outward normals for a profile walked bottom -> top on the outside.
            for tri in ((a, b, c), (a, c, d)):
                if len(set(tri)) == 3:
                    faces.append(tri)
    return verts, faces


def extrude(polygon: list[tuple[float, float]], height: float, fan_centre: bool):
    """Closed prism of a counter-clockwise polygon; caps fanned from the centre (star-shaped
    polygons) or stitched as a strip between the two halves of the outline (the crescent)."""
    n = len(polygon)
    verts = [(x, y, 0.0) for x, y in polygon] + [(x, y, height) for x, y in polygon]
    faces = []
    for k in range(n):
        a, b = k, (k + 1) % n
        faces += [(a, b, n + b), (a, n + b, n + a)]
    if fan_centre:
        verts += [(0.0, 0.0, 0.0), (0.0, 0.0, height)]
        c0, c1 = 2 * n, 2 * n + 1
        for k in range(n):
            a, b = k, (k + 1) % n
            faces += [(c0, b, a), (c1, n + a, n + b)]
    else:
        half = n // 2
        # Outline = outer arc (0..half-1) then inner arc back (half..n-1): quads across.
        for k in range(half - 1):
            o0, o1 = k, k + 1
            i0, i1 = n - 1 - k, n - 2 - k
            faces += [(o0, i1, o1), (o0, i0, i1)]
            faces += [(n + o0, n + o1, n + i1), (n + o0, n + i1, n + i0)]
    return verts, faces


def write(name: str, mesh) -> None:
    verts, faces = mesh
    lines = [f"# {name}: held-out mesh object, metres (assets/objects/heldout/generate.py)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (HERE / f"{name}.obj").write_text("\n".join(lines) + "\n")


def main() -> None:
    write(
        "vase",
        revolve(
            [(0, 0), (0.03, 0), (0.036, 0.03), (0.03, 0.07), (0.016, 0.1), (0.021, 0.12), (0, 0.12)]
        ),
    )
    write(
        "pear",
        revolve(
            [
                (0, 0),
                (0.02, 0.002),
                (0.033, 0.02),
                (0.031, 0.045),
                (0.019, 0.065),
                (0.014, 0.083),
                (0.006, 0.094),
                (0, 0.096),
            ]
        ),
    )
    star = []
    for k in range(10):
        r = 0.045 if k % 2 == 0 else 0.02
        a = math.pi / 2 + math.pi * k / 5
        star.append((r * math.cos(a), r * math.sin(a)))
    write("star_prism", extrude(star, 0.04, fan_centre=True))
    outer = [(0.045 * math.cos(a), 0.045 * math.sin(a)) for a in _arc(-2.1, 2.1, 14)]
    inner = [(0.027 * math.cos(a), 0.027 * math.sin(a)) for a in _arc(2.1, -2.1, 14)]
    write("crescent", extrude(outer + inner, 0.035, fan_centre=False))


def _arc(a0: float, a1: float, n: int) -> list[float]:
    return [a0 + (a1 - a0) * k / (n - 1) for k in range(n)]


if __name__ == "__main__":
    main()
