"""dsdnet.sim: the task worlds' scenes photographed in MuJoCo, read by the network.

Needs the sim extra (``pip install './python[sim]'``: ``mujoco==3.17.0``) and an OpenGL that
works without a display (``MUJOCO_GL=osmesa``, the default here, with Debian's
``libosmesa6``; or ``egl``).

    from dsdnet import sim
    scene = sim.scene("pickplace-random", seed=1, index=0)     # the world's scene dict
    photo, camera = sim.photograph("pickplace-random", scene)  # (480, 640, 3) uint8, calibration
    x = sim.network_input(photo, camera, "pickplace-random")   # (3, 150, 150) uint8
    table = sim.evaluate("runs/pickplace", scenes=200)         # photographed vs drawn
    physics = sim.run("runs/pickplace", scenes=200, joining="stop")   # executed in MuJoCo physics
    print(sim.format_table([physics]))                          # success, failure classes, tracking

``python -m dsdnet.sim photo|evaluate|run|report|run-report`` and ``dsdnet sim ...`` do the same
from a shell (docs/sim.md).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional

import numpy as np

# MuJoCo picks its OpenGL when it is first imported: headless unless told otherwise.
os.environ.setdefault("MUJOCO_GL", "osmesa")

from .. import _native  # noqa: E402
from .evaluate import evaluate, overlay  # noqa: E402
from .execute import format_table, run  # noqa: E402
from .physics import Episode, PhysicsSettings, run_episode  # noqa: E402
from .render import (  # noqa: E402
    MUJOCO_VERSION,
    Photographer,
    RenderError,
    calibration,
    photograph,
    scene_xml,
)
from .scenes import CameraSettings, plane  # noqa: E402

__all__ = [
    "CameraSettings",
    "Episode",
    "PhysicsSettings",
    "format_table",
    "run",
    "run_episode",
    "MUJOCO_VERSION",
    "Photographer",
    "RenderError",
    "calibration",
    "evaluate",
    "network_input",
    "overlay",
    "photograph",
    "plane",
    "scene",
    "scene_xml",
]


def scene(task: str, seed: int = 1, index: int = 0) -> Dict[str, Any]:
    """Scene ``index`` of the dataset ``dsdnet generate --task TASK --seed SEED`` makes."""
    return json.loads(_native.scene(task, int(seed), int(index)))


def network_input(photo: np.ndarray, camera: Dict[str, Any], task: str) -> np.ndarray:
    """The network's input ``(C, H, W)`` uint8 from a photograph ``(H, W, 3)`` uint8 and its
    camera's calibration (a dict as ``camera.json`` holds it): rectified onto the task's
    frame, and for cutting segmented into the object's silhouette (the Rust library's
    ``camera::network_input``, as ``dsdnet predict --camera`` does it)."""
    photo = np.ascontiguousarray(photo, dtype=np.uint8)
    return _native.network_input(photo, json.dumps(camera), task)
