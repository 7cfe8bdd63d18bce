"""The objects to grasp: a user's meshes, folders, manifests and object URDFs as task objects.

An entry of a task's ``objects`` list is a name (a built-in object, a held-out mesh,
``"procedural"``) or a table naming files: ``{"mesh": PATH}``, ``{"dir": PATH}`` (every mesh
under a folder, or the tables of a manifest ``.toml``), ``{"urdf": PATH}``, with the options
``scale`` or ``fit_extent``, ``name``, ``mass`` or ``density``, ``material``, ``friction`` and
``up``. The native core resolves them (scans, hashes, checks names), loads and repairs the
meshes and convex-decomposes them with V-HACD (cached by content and parameters); an import
report gives every repair, any fallback the decomposition's time or memory budget forced,
the pieces, the volume error against the mesh, the mass, and whether the hand can grasp the
object at all.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from trigrasp import _native

#: Suffixes of the mesh files an entry or a folder scan takes.
MESH_SUFFIXES = (".obj", ".stl", ".ply")

#: The keys of an object table that hold paths.
PATH_KEYS = ("mesh", "dir", "urdf")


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


def looks_like_path(value: str) -> bool:
    """Whether a ``--objects`` value names a file or folder rather than an object name.

    An existing path, a value with a path separator, or one ending in a mesh, ``.urdf`` or
    ``.toml`` suffix is a path; object names have none of these.
    """
    if os.path.exists(value) or "/" in value or os.sep in value:
        return True
    return value.lower().endswith((*MESH_SUFFIXES, ".urdf", ".toml"))


def object_entry(
    value: str, scale: float | None = None, fit_extent: float | None = None
) -> str | dict[str, Any]:
    """One ``--objects`` value as an ``objects`` entry: a name as it is, a path as a table.

    A folder or a ``.toml`` manifest becomes ``{"dir": ...}``, a ``.urdf`` file
    ``{"urdf": ...}``, anything else ``{"mesh": ...}``, with an absolute path and ``scale``
    or ``fit_extent`` when given.
    """
    if not looks_like_path(value):
        return value
    path = Path(value).expanduser().absolute()
    suffix = path.suffix.lower()
    if path.is_dir() or suffix == ".toml":
        key = "dir"
    elif suffix == ".urdf":
        key = "urdf"
    else:
        key = "mesh"
    entry: dict[str, Any] = {key: str(path)}
    if scale is not None:
        entry["scale"] = scale
    if fit_extent is not None:
        entry["fit_extent"] = fit_extent
    return entry


def object_entries(
    values: Iterable[str], scale: float | None = None, fit_extent: float | None = None
) -> list[str | dict[str, Any]]:
    """``--objects`` values (names and paths, mixed) as ``objects`` entries, in order."""
    return [object_entry(v, scale, fit_extent) for v in values]


def absolute_paths(entries: Sequence[Any], base: Path) -> list[Any]:
    """``entries`` with the relative paths of their tables made absolute against ``base``.

    A TOML run file's paths are relative to its folder; the native core resolves relative
    paths against the working directory, so the loader fixes them here. Anything that is
    not a table with a string path is left for the core to judge.
    """
    out: list[Any] = []
    for entry in entries:
        if isinstance(entry, Mapping):
            entry = dict(entry)
            for key in PATH_KEYS:
                value = entry.get(key)
                if isinstance(value, str) and value and not Path(value).expanduser().is_absolute():
                    entry[key] = str(base / value)
                elif isinstance(value, str) and value.startswith("~"):
                    entry[key] = str(Path(value).expanduser())
        out.append(entry)
    return out


def pin_objects(entries: Sequence[Any]) -> list[Any]:
    """Resolves ``entries`` without loading a mesh: one table per file object.

    Folders are scanned, manifests and URDFs read and every file hashed; each file object
    becomes a table with its absolute path, its name and its content ``digest``, so that a
    later run of the same configuration loads the same objects or refuses a file that
    changed, naming it. Names stay as they are.
    """
    return list(_native.resolve_objects(json.dumps(list(entries))))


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


def import_objects(
    entries: Sequence[Any],
    resolution: int | None = None,
    concavity: float | None = None,
    max_convex_hulls: int | None = None,
    cache_dir: str | None = None,
    repair: bool = True,
    max_seconds: float | None = None,
    max_memory_mb: float | None = None,
) -> list[dict[str, Any]]:
    """Imports every file object of ``entries`` (tables): one import report each, in order.

    The objects are loaded and decomposed in parallel through the cache, as a task loads
    them; the other arguments as for :func:`import_mesh`.
    """
    params = vhacd_params(resolution, concavity, max_convex_hulls)
    reports = _native.objects_import_sources(
        json.dumps(list(entries)),
        params,
        cache_dir,
        repair=repair,
        max_seconds=max_seconds,
        max_memory_mb=max_memory_mb,
    )
    return [dict(r) for r in reports]
