"""Camera pictures of a simulated world, rendered headless with PyBullet's TinyRenderer.

:func:`snapshot` renders one RGB picture (``H×W×3`` ``uint8``) from an eye point looking at a
target point, with PyBullet's software renderer (``ER_TINY_RENDERER``, which works in a
``DIRECT`` client, no display needed). The demos keep a few of them as the key moments of a
scenario (:attr:`kb_expect.sim.recording.Recording.frames`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from kb_expect.errors import InputError
from kb_expect.sim.world import SimWorld

__all__ = ["snapshot"]


def snapshot(sim: SimWorld, eye: Sequence[float], target: Sequence[float], *,
             width: int = 480, height: int = 360, fov: float = 60.0,
             light: Sequence[float] | None = None) -> np.ndarray:
    """The picture seen from ``eye`` looking at ``target`` (world points; z up).

    Parameters
    ----------
    width, height:
        Pixels (16 to 2048 each).
    fov:
        Vertical field of view in degrees.
    light:
        The direction the light comes from (a world vector), without shadows; by default
        TinyRenderer's own light.
    """
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or not 16 <= value <= 2048:
            raise InputError(f"must be a whole number of pixels in [16, 2048], got {value!r}",
                             field=name)
    pb, c = sim.pb, sim.client
    view = pb.computeViewMatrix(list(map(float, eye)), list(map(float, target)), [0, 0, 1],
                                physicsClientId=c)
    proj = pb.computeProjectionMatrixFOV(fov, width / height, 0.05, 30.0, physicsClientId=c)
    lighting: dict[str, object] = {}
    if light is not None:
        lighting = {"lightDirection": [float(v) for v in light], "shadow": 0}
    _, _, rgba, _, _ = pb.getCameraImage(width, height, view, proj,
                                         renderer=pb.ER_TINY_RENDERER, physicsClientId=c,
                                         **lighting)
    image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(image[:, :, :3])
