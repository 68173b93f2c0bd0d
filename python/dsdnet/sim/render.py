"""Photographs of the MuJoCo scenes, and the calibration of the camera that took them."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

import numpy as np

from . import scenes as _scenes
from .scenes import CameraSettings

MUJOCO_VERSION = "3.17.0"


class RenderError(RuntimeError):
    """MuJoCo could not render (no OpenGL: install Debian's ``libosmesa6`` and set
    ``MUJOCO_GL=osmesa``, or use ``egl`` with a GPU driver)."""


def _mujoco():
    # Headless by default: OSMesa renders on the CPU without a display.
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    if os.environ["MUJOCO_GL"] == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        import mujoco  # noqa: PLC0415
    except ImportError as e:
        raise RenderError(
            f"the sim extra is not installed ({e}): pip install './python[sim]' "
            f"(mujoco=={MUJOCO_VERSION})"
        ) from e
    except Exception as e:  # mujoco refuses a MUJOCO_GL it does not know at import
        raise RenderError(
            f"MuJoCo could not start (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {e}; "
            "use MUJOCO_GL=osmesa (Debian's libosmesa6) or egl"
        ) from e
    if mujoco.__version__ != MUJOCO_VERSION:
        raise RenderError(
            f"mujoco {mujoco.__version__} is installed; dsdnet.sim is pinned to {MUJOCO_VERSION} "
            "(pip install './python[sim]')"
        )
    return mujoco


def scene_xml(task: str, scene: Dict[str, Any], settings: Optional[CameraSettings] = None) -> str:
    """The MJCF of ``scene`` (a task world's scene dict) for ``task``."""
    world = scene.get("world")
    if task == "cutting":
        if world != "cutting":
            raise ValueError(f"a cutting photograph needs a cutting scene, not {world!r}")
        return _scenes.cutting_xml(scene, settings)
    if task in ("pickplace-fixed", "pickplace-random"):
        if world != "pick-place":
            raise ValueError(f"a pick-and-place photograph needs a pick-and-place scene, not {world!r}")
        return _scenes.pickplace_xml(scene, settings)
    raise ValueError(f"unknown task {task!r} (expected cutting, pickplace-fixed or pickplace-random)")


def calibration(model, data, settings: CameraSettings, task: str,
                plane_height: Optional[float] = None) -> Dict[str, Any]:
    """The calibration (camera.json) of the camera ``photo`` of a compiled scene: OpenCV's
    pinhole model and pixel convention, the world-to-camera pose, the task's plane."""
    mujoco = _mujoco()
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "photo")
    fovy = float(model.cam_fovy[cam])
    h, w = settings.height, settings.width
    f = 0.5 * h / np.tan(np.radians(fovy) / 2.0)
    xmat = np.asarray(data.cam_xmat[cam]).reshape(3, 3)  # columns: x right, y up, z back
    rotation = np.stack([xmat[:, 0], -xmat[:, 1], -xmat[:, 2]])
    translation = -rotation @ np.asarray(data.cam_xpos[cam])
    return {
        "image_size": [h, w],
        "intrinsics": {"fx": f, "fy": f, "cx": w / 2.0 - 0.5, "cy": h / 2.0 - 0.5},
        "distortion": [0.0] * 5,
        "pose": {"rotation": rotation.tolist(), "translation": translation.tolist()},
        "plane": _scenes.plane(task, plane_height),
    }


class Photographer:
    """Renders scenes with one MuJoCo renderer per scene size (reuse it for many scenes;
    ``close()`` when done)."""

    def __init__(self, settings: Optional[CameraSettings] = None) -> None:
        self.settings = settings or CameraSettings()
        self._mujoco = _mujoco()

    def compile(self, task: str, scene: Dict[str, Any]):
        """The compiled model and a forward-computed data of ``scene``."""
        mujoco = self._mujoco
        model = mujoco.MjModel.from_xml_string(scene_xml(task, scene, self.settings))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        return model, data

    def photograph(self, task: str, scene: Dict[str, Any],
                   plane_height: Optional[float] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """``(photo, calibration)``: an ``(H, W, 3)`` uint8 photograph of ``scene`` and the
        calibration of the camera that took it."""
        model, data = self.compile(task, scene)
        return self.render(model, data), calibration(model, data, self.settings, task, plane_height)

    def render(self, model, data, camera: str = "photo") -> np.ndarray:
        """One frame of ``camera``."""
        mujoco = self._mujoco
        s = self.settings
        try:
            renderer = mujoco.Renderer(model, height=s.height, width=s.width)
        except Exception as e:  # mujoco raises several kinds when no GL context can be made
            raise RenderError(
                f"MuJoCo could not open an OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {e}; "
                "install libosmesa6 (Debian) and set MUJOCO_GL=osmesa, or egl with a GPU driver"
            ) from e
        try:
            renderer.update_scene(data, camera=camera)
            return np.ascontiguousarray(renderer.render())
        finally:
            renderer.close()

    def close(self) -> None:
        """Nothing is held between photographs; kept for symmetry with MuJoCo's renderer."""


def photograph(task: str, scene: Dict[str, Any], settings: Optional[CameraSettings] = None,
               plane_height: Optional[float] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
    """``(photo, calibration)`` of one scene (see :class:`Photographer`)."""
    return Photographer(settings).photograph(task, scene, plane_height)
