"""Depth camera and object perception (SPEC section 4, thesis section 4.5).

The camera and the perception pipeline run in the native core: a pinhole depth camera 1.02 m
above the table looking straight down (256 x 256, 40 degree field of view), rendered by ray
casting the collision world, and Otsu segmentation, largest contour and outline resampling on
its image. These functions expose them for a table with one built-in object; the task uses
the same code through the Rust API.

Conventions: lengths in metres, world (table) coordinates with the table top at z = 0 and
centre (0.6, 0); depth is along the optical axis, NaN where the sensor measured nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trigrasp import _native

#: Statuses of :attr:`Perception.status` besides ``"ok"``.
DEGENERATE_STATUSES: tuple[str, ...] = (
    "nothing_in_view",
    "cut_by_border",
    "touching_gripper_shadow",
    "multiple_objects",
    "objects_touching",
)


@dataclass(frozen=True)
class Perception:
    """What the camera saw of the object.

    ``status`` is ``"ok"`` or one of :data:`DEGENERATE_STATUSES`; in a degenerate scene the
    estimate fields hold the largest blob's estimate where there is one (use with care) and
    are ``None`` otherwise.
    """

    #: ``"ok"`` or the degeneracy.
    status: str
    #: Blobs above the table large enough to count.
    blobs: int
    #: Object height above the table, m.
    height: float | None
    #: Centroid of the top view, world ``(x, y)``, m.
    position: NDArray[np.float64] | None
    #: Principal axis direction, rad in (-pi/2, pi/2].
    yaw: float | None
    #: Square root of the ratio of principal second moments (1: round or square).
    elongation: float | None
    #: Outline points ``(N, 2)``, world x, y, uniform in arc length, counter-clockwise.
    outline: NDArray[np.float64] | None
    #: Pixels of the object.
    pixels: int

    @property
    def ok(self) -> bool:
        """True when the scene is not degenerate."""
        return self.status == "ok"

    @classmethod
    def from_dict(cls, report: Mapping[str, Any]) -> Perception:
        """Build from the native core's JSON report."""
        e = report.get("estimate")
        if e is None:
            return cls(report["status"], report["blobs"], None, None, None, None, None, 0)
        return cls(
            status=report["status"],
            blobs=report["blobs"],
            height=float(e["height_m"]),
            position=np.asarray(e["position"], dtype=np.float64),
            yaw=float(e["yaw_rad"]),
            elongation=float(e["elongation"]),
            outline=np.asarray(e["outline"], dtype=np.float64).reshape(-1, 2),
            pixels=int(e["pixels"]),
        )


def depth_image(
    obj: str, x: float = 0.6, y: float = 0.0, yaw: float = 0.0, noise_seed: int | None = None
) -> NDArray[np.float32]:
    """The ``(256, 256)`` float32 depth image of built-in object ``obj`` at ``(x, y, yaw)``.

    Rows run along world -y, columns along +x. ``noise_seed`` turns on the Kinect-like noise
    (Gaussian, missing pixels, disparity quantisation) with that seed.
    """
    return _native.render_depth(obj, x, y, yaw, noise_seed)


def perceive(
    obj: str,
    x: float = 0.6,
    y: float = 0.0,
    yaw: float = 0.0,
    noise_seed: int | None = None,
    points: int = 32,
) -> Perception:
    """Perceive built-in object ``obj`` placed at ``(x, y, yaw)`` on the table."""
    return Perception.from_dict(_native.perceive(obj, x, y, yaw, noise_seed, points))
