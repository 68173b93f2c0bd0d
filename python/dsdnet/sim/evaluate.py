"""A run scored on MuJoCo photographs of fresh scenes, beside the same scenes drawn."""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from .. import _native
from .render import MUJOCO_VERSION, Photographer
from .scenes import CameraSettings

PathLike = Union[str, "os.PathLike[str]"]
MARKER = "sim.json"


def _task_of(run: Path) -> str:
    with open(run / "run.json", encoding="utf-8") as f:
        return json.load(f)["data"]["task"]


def _figures(scored: Dict[str, Any]) -> Dict[str, Any]:
    s = scored["summary"]
    errors = s.get("errors") or {}
    return {
        "success_percent": 100.0 * s["success_rate"],
        "successes": s["successes"],
        "total": s["total"],
        "rmse": errors.get("rmse"),
        "dtw": errors.get("dtw"),
        "count_right_percent": None if s.get("count_accuracy") is None else 100.0 * s["count_accuracy"],
        "summary": s,
        "passed": scored["passed"],
        "counts": scored["counts"],
    }


def _prepare(out: Optional[Path]) -> Path:
    """A staging folder beside ``out`` (published by rename at the end)."""
    if out is None:
        return Path(tempfile.mkdtemp(prefix="dsdnet-sim-"))
    out = out.resolve()
    if out == Path.cwd().resolve() or out in Path.cwd().resolve().parents:
        raise ValueError(f"{out}: refusing to write into the current folder or one of its ancestors")
    if out.exists() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise ValueError(f"{out}: not empty and not written by dsdnet.sim (no {MARKER}); refusing to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))


def _publish(staged: Path, out: Path) -> None:
    out = out.resolve()
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
        os.replace(out, old / "previous")
        os.replace(staged, out)
        shutil.rmtree(old)
    else:
        os.replace(staged, out)


def evaluate(run: PathLike, scenes: int = 200, seed: int = 1000, out: Optional[PathLike] = None,
             settings: Optional[CameraSettings] = None, keep_photos: int = 4,
             progress: bool = False) -> Dict[str, Any]:
    """Photographs ``scenes`` fresh scenes (the ones ``dsdnet evaluate --run RUN --fresh
    SCENES --seed SEED`` scores), turns each photograph into the network's input through the
    camera's calibration (``network_input``), predicts, and judges the motion against the
    scene's true geometry (kinematic, as ``dsdnet evaluate``); the same scenes drawn as
    training draws them are scored beside. Writes ``OUT/sim.json`` (the figures and every
    scene's outcome), ``OUT/scenes`` (the fresh scenes as a dataset), ``OUT/inputs.npy``
    (the rectified inputs) and the first ``keep_photos`` photographs with their calibration
    in ``OUT/photos``; returns what ``sim.json`` holds."""
    from .. import Dataset  # noqa: PLC0415
    from . import network_input  # noqa: PLC0415

    run = Path(run)
    task = _task_of(run)
    if not 1 <= scenes <= 100_000:
        raise ValueError(f"scenes: {scenes} must be 1 to 100000")
    out_path = Path(out) if out is not None else None
    staged = _prepare(out_path)
    try:
        scenes_dir = staged / "scenes"
        _native.fresh_scenes(os.fspath(run), int(scenes), int(seed), os.fspath(scenes_dir))
        data = Dataset.load(scenes_dir)
        photographer = Photographer(settings)
        inputs = np.empty(data.images.shape, dtype=np.uint8)
        photos_dir = staged / "photos"
        photos_dir.mkdir()
        started = time.perf_counter()
        for i, scene in enumerate(data.scenes):
            photo, calib = photographer.photograph(task, scene)
            inputs[i] = network_input(photo, calib, task)
            if i < keep_photos:
                _keep(photos_dir, i, photo, calib, inputs[i])
            if progress:
                print(f"\rphotographed {i + 1}/{scenes}", end="", file=sys.stderr, flush=True)
        if progress:
            print(file=sys.stderr)
        seconds = time.perf_counter() - started
        np.save(staged / "inputs.npy", inputs)
        photographed = _figures(json.loads(_native.score_images(os.fspath(run), os.fspath(scenes_dir), inputs)))
        drawn = _figures(json.loads(_native.score_images(os.fspath(run), os.fspath(scenes_dir), None)))
        s = photographer.settings
        result = {
            "format": "dsdnet-sim-evaluation",
            "version": 1,
            "run": os.fspath(run),
            "task": task,
            "scenes": scenes,
            "seed": seed,
            "mujoco": MUJOCO_VERSION,
            "camera": {"width": s.width, "height": s.height, "fovy_deg": s.fovy_deg,
                       "tilt_deg": s.tilt_deg, "azimuth_deg": s.azimuth_deg},
            "photo_seconds": seconds / scenes,
            "drawn": drawn,
            "photographed": photographed,
            "drop_points": drawn["success_percent"] - photographed["success_percent"],
        }
        (staged / MARKER).write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
        if out_path is not None:
            _publish(staged, out_path)
        else:
            shutil.rmtree(staged)
        return result
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise


def _keep(folder: Path, i: int, photo: np.ndarray, calib: Dict[str, Any], x: np.ndarray) -> None:
    from PIL import Image  # noqa: PLC0415

    Image.fromarray(photo).save(folder / f"{i:04d}.png")
    (folder / f"{i:04d}.json").write_text(json.dumps(calib, indent=1) + "\n", encoding="utf-8")
    img = x[0] if x.shape[0] == 1 else x.transpose(1, 2, 0)
    Image.fromarray(np.ascontiguousarray(img)).save(folder / f"{i:04d}-input.png")


def project(calib: Dict[str, Any], points: np.ndarray) -> np.ndarray:
    """Photo pixels ``(N, 2)`` of task points ``(N, 2)`` on the calibration's plane (OpenCV's
    pinhole with distortion, as the Rust ``Calibration::project``)."""
    p = calib["plane"]
    world = (np.asarray(p["origin"])[None, :] + points[:, :1] * np.asarray(p["x_axis"])[None, :]
             + points[:, 1:2] * np.asarray(p["y_axis"])[None, :])
    r = np.asarray(calib["pose"]["rotation"])
    c = world @ r.T + np.asarray(calib["pose"]["translation"])[None, :]
    x, y = c[:, 0] / c[:, 2], c[:, 1] / c[:, 2]
    k1, k2, p1, p2, k3 = calib.get("distortion", [0.0] * 5)
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    k = calib["intrinsics"]
    return np.stack([k["fx"] * xd + k["cx"], k["fy"] * yd + k["cy"]], axis=1)


def overlay(photo: np.ndarray, calib: Dict[str, Any], positions: np.ndarray,
            colour=(0, 200, 255), width: int = 3) -> np.ndarray:
    """``photo`` with a motion's path (its first two DoFs, task units) drawn through the
    camera onto the task's plane."""
    from PIL import Image, ImageDraw  # noqa: PLC0415

    img = Image.fromarray(np.ascontiguousarray(photo))
    draw = ImageDraw.Draw(img)
    pts = project(calib, np.asarray(positions, dtype=float)[:, :2])
    draw.line([tuple(p) for p in pts], fill=tuple(colour), width=width)
    return np.asarray(img)


def format_table(results: Sequence[Dict[str, Any]]) -> str:
    """The Markdown table of one or more :func:`evaluate` results."""
    rows = ["| task | scenes (seed) | drawn: success % | photographed: success % | drop (points) | count right % drawn / photographed | RMSE drawn / photographed |",
            "|---|---|---:|---:|---:|---|---|"]
    for r in results:
        d, p = r["drawn"], r["photographed"]

        def f(v, fmt="{:.4f}"):
            return "–" if v is None else fmt.format(v)

        rows.append(
            f"| {r['task']} | {r['scenes']} ({r['seed']}) | {d['success_percent']:.2f} | "
            f"{p['success_percent']:.2f} | {r['drop_points']:+.2f} | "
            f"{f(d['count_right_percent'], '{:.1f}')} / {f(p['count_right_percent'], '{:.1f}')} | "
            f"{f(d['rmse'])} / {f(p['rmse'])} |"
        )
    return "\n".join(rows)


LIGHT_VIEWS = ("gradient", "vignette", "shadow", "pitch")
REPORT_TASKS = ("cutting", "pickplace-random")


def report(reproduce: PathLike, scenes: int = 200, seed: int = 1000, out: Optional[PathLike] = None,
           settings: Optional[CameraSettings] = None, progress: bool = False) -> str:
    """The camera table of docs/sim.md and README from one ``dsdnet reproduce`` folder: for
    each of its cutting and pickplace-random DSDNet runs, ``scenes`` fresh scenes
    photographed (:func:`evaluate`) beside the same scenes drawn, and drawn under uneven
    light (``dsdnet evaluate --fresh SCENES --seed SEED --view gradient|vignette|shadow|
    pitch``). Writes ``OUT/TASK/`` (each :func:`evaluate`'s folder) and ``OUT/report.md``;
    returns the Markdown."""
    from .. import evaluate as evaluate_run  # noqa: PLC0415

    root = Path(reproduce)
    out_path = Path(out) if out is not None else None
    rows = []
    for task in REPORT_TASKS:
        run = root / task / "runs" / "dsdnet"
        if not (run / "run.json").is_file():
            raise FileNotFoundError(f"{run}: no DSDNet run (dsdnet reproduce --experiment {task} --out {root})")
        if progress:
            print(f"== {task}: photographing {scenes} scenes", file=sys.stderr, flush=True)
        result = evaluate(run, scenes=scenes, seed=seed, settings=settings,
                          out=None if out_path is None else out_path / task)
        views = {}
        for view in LIGHT_VIEWS:
            if progress:
                print(f"== {task}: drawn, view {view}", file=sys.stderr, flush=True)
            views[view] = 100.0 * evaluate_run(run, fresh=scenes, seed=seed, view=view)["success_rate"]
        rows.append((result, views))
    text = format_report(rows)
    if out_path is not None:
        out_path.mkdir(parents=True, exist_ok=True)
        tmp = out_path / ".report.md.tmp"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, out_path / "report.md")
    return text


def format_report(rows) -> str:
    """The Markdown of :func:`report`'s rows ``(evaluate result, {view: success %})``."""
    head = ["| task (DSDNet, reproduce quick) | fresh scenes (seed) | drawn | photographed (drop) | count right drawn / photographed | "
            + " | ".join(f"drawn, {v}" for v in LIGHT_VIEWS) + " |",
            "|---|---|---:|---:|---|" + "---:|" * len(LIGHT_VIEWS)]
    for r, views in rows:
        d, p = r["drawn"], r["photographed"]

        def count(v):
            return "–" if v is None else f"{v:.1f}"

        cells = " | ".join(
            f"{views[v]:.2f} ({round(views[v] - d['success_percent'], 2) + 0.0:+.2f})" for v in LIGHT_VIEWS
        )
        head.append(
            f"| {r['task']} ({'cuts' if r['task'] == 'cutting' else 'blocks'} %) | {r['scenes']} ({r['seed']}) | "
            f"{d['success_percent']:.2f} | {p['success_percent']:.2f} ({round(p['success_percent'] - d['success_percent'], 2) + 0.0:+.2f}) | "
            f"{count(d['count_right_percent'])} / {count(p['count_right_percent'])} | {cells} |"
        )
    return "\n".join(head) + "\n"
