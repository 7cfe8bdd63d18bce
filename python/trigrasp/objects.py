"""The objects to grasp: importing a mesh (OBJ, STL or PLY) as a graspable object.

The native core repairs the mesh as real exports need (welds duplicate vertices, drops
degenerate and duplicate triangles, orients it consistently and outward, closes small holes),
convex-decomposes it with V-HACD (cached by content and parameters) within a time and memory
budget, and reports every repair, any fallback the budget forced, the pieces, the volume error
of the decomposition against the mesh, the mass from the material's density, and whether the
object fits the gripper.
"""

from __future__ import annotations

import json
from typing import Any

from trigrasp import _native


def vhacd_params(
    resolution: int | None = None,
    concavity: float | None = None,
    max_convex_hulls: int | None = None,
) -> str | None:
    """The V-HACD parameters (JSON) with the given values over the core's defaults.

    None when every value is None: the core then uses its defaults.
    """
    overrides = {
        key: value
        for key, value in (
            ("resolution", resolution),
            ("concavity", concavity),
            ("max_convex_hulls", max_convex_hulls),
        )
        if value is not None
    }
    if not overrides:
        return None
    # The core takes the parameters whole: fill in the defaults of those not given.
    return json.dumps(_native.vhacd_params(json.dumps(overrides)))


def import_mesh(
    file: str,
    scale: float = 1.0,
    material: str = "plastic",
    resolution: int | None = None,
    concavity: float | None = None,
    max_convex_hulls: int | None = None,
    cache_dir: str | None = None,
    repair: bool = True,
    max_seconds: float | None = None,
    max_memory_mb: float | None = None,
) -> dict[str, Any]:
    """Imports the mesh ``file`` and returns the import report (the module docs).

    ``scale`` multiplies the file's coordinates (0.001 for millimetres); ``material`` names
    a material preset; the V-HACD values left None keep the core's defaults; ``cache_dir``
    holds the decompositions (None: ``$TRIGRASP_CACHE_DIR`` or ``~/.cache/trigrasp``).
    ``repair=False`` refuses a defective mesh instead of repairing it; ``max_seconds`` and
    ``max_memory_mb`` bound the decomposition (None: the core's defaults). Ctrl-C stops the
    decomposition and raises ``KeyboardInterrupt``.
    """
    params = vhacd_params(resolution, concavity, max_convex_hulls)
    return dict(
        _native.objects_import(
            file,
            scale,
            material,
            params,
            cache_dir,
            repair=repair,
            max_seconds=max_seconds,
            max_memory_mb=max_memory_mb,
        )
    )
