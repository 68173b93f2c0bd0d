"""A run's predicted motions executed in physics on fresh scenes: the physics table.

``run(...)`` predicts every fresh scene's motion from its photograph (or its drawing),
executes it in MuJoCo (``physics.run_episode``) and judges it from the physics state; the
kinematic judge of the commanded path stands beside it, so the drop that physics alone
causes is visible. ``python -m dsdnet.sim run`` and ``dsdnet sim run`` call it.
"""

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
from . import physics
from .render import MUJOCO_VERSION, Photographer, calibration
from .scenes import CameraSettings

PathLike = Union[str, "os.PathLike[str]"]
FORMAT = "dsdnet-sim-physics"
INPUTS = ("photographed", "drawn")


def _task_of(run: Path) -> str:
    with open(run / "run.json", encoding="utf-8") as f:
        return json.load(f)["data"]["task"]


def _inputs(task: str, data, source: str, progress: bool) -> np.ndarray:
    """The network's inputs of every scene: photographed through the camera and rectified,
    or the drawings."""
    from . import network_input  # noqa: PLC0415

    if source == "drawn":
        return np.ascontiguousarray(data.images)
    photographer = Photographer()
    out = np.empty(data.images.shape, dtype=np.uint8)
    for i, scene in enumerate(data.scenes):
        photo, calib = photographer.photograph(task, scene)
        out[i] = network_input(photo, calib, task)
        if progress:
            print(f"\rphotographed {i + 1}/{len(data.scenes)}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return out


def _factory(motion, joining: str, switch: Dict[str, Any]):
    """``switch``: the executor's ``switch_at``, ``arrive_within``, ``via_within`` and
    ``blend``."""
    def make(gain: float):
        ex = motion.executor(joining=joining, phase_stop_gain=gain, **switch)
        return ex, motion.dt, motion.dmps()[0].y0

    return make


class _Recorder:
    """Frames of an episode from the scene's camera, the predicted path drawn over them."""

    def __init__(self, task: str, planned: Optional[np.ndarray], width: int = 320,
                 height: int = 240) -> None:
        self.task = task
        self.planned = planned
        self.settings = CameraSettings(width=width, height=height)
        self.renderer = None
        self.calib = None

    def __call__(self, model, data) -> np.ndarray:
        from . import render  # noqa: PLC0415
        from .evaluate import overlay  # noqa: PLC0415

        mujoco = render._mujoco()
        if self.renderer is None:
            self.renderer = mujoco.Renderer(model, height=self.settings.height, width=self.settings.width)
            self.calib = calibration(model, data, self.settings, self.task, plane_height=0.0)
        self.renderer.update_scene(data, camera="photo")
        frame = np.ascontiguousarray(self.renderer.render())
        if self.planned is not None and len(self.planned) > 1:
            frame = overlay(frame, self.calib, self.planned, width=1)
        return frame

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def _planned(factory) -> Optional[np.ndarray]:
    """The motion's commanded path without a robot (for the video's overlay)."""
    try:
        ex, dt, y0 = factory(0.0)
    except ValueError:
        return None
    rows = [np.asarray(y0, dtype=float)]
    while not ex.finished and len(rows) < 100_000:
        y, _, _ = ex.step(dt)
        rows.append(y.copy())
    path = np.asarray(rows)
    return path if np.all(np.isfinite(path)) else None


def save_gif(frames: Sequence[np.ndarray], path: PathLike, fps: float = 10.0) -> None:
    """An animated GIF of ``frames`` (written beside and renamed into place)."""
    from PIL import Image  # noqa: PLC0415

    if not frames:
        raise ValueError("no frames to write")
    path = Path(path)
    images = [Image.fromarray(f).convert("P", palette=Image.ADAPTIVE, colors=128) for f in frames]
    tmp = path.with_name(f".{path.name}.tmp.gif")
    images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                   optimize=True)
    os.replace(tmp, path)


def aggregate(task: str, episodes: Sequence[physics.Episode], simulated_s: float,
              wall_s: float) -> Dict[str, Any]:
    """The table's figures of a set of episodes."""
    passed = sum(sum(e.passed) for e in episodes)
    total = sum(len(e.passed) for e in episodes)
    kinematic = sum(sum(e.kinematic) for e in episodes)
    finished = [e for e in episodes if e.outcome in ("done", "no-block")]
    rms = [e.tracking_rms for e in episodes if e.steps > 0]
    outcomes: Dict[str, int] = {}
    for e in episodes:
        outcomes[e.outcome] = outcomes.get(e.outcome, 0) + 1
    return {
        "unit": "cuts" if task == "cutting" else "blocks",
        "successes": passed,
        "total": total,
        "success_percent": 100.0 * passed / total if total else None,
        "kinematic_successes": kinematic,
        "kinematic_percent": 100.0 * kinematic / total if total else None,
        "mean_duration_s": float(np.mean([e.duration_s for e in finished])) if finished else None,
        "failures": physics.failure_counts(episodes),
        "outcomes": dict(sorted(outcomes.items())),
        "tracking_max": max((e.tracking_max for e in episodes), default=0.0),
        "tracking_rms": float(np.sqrt(np.mean(np.square(rms)))) if rms else 0.0,
        "boundary_position_jump": max((e.boundary_position_jump for e in episodes), default=0.0),
        "boundary_velocity_jump": max((e.boundary_velocity_jump for e in episodes), default=0.0),
        "real_time_factor": simulated_s / wall_s if wall_s > 0 else None,
    }


def fresh(run: PathLike, scenes: int, seed: int):
    """The ``scenes`` fresh scenes of ``seed`` that ``dsdnet evaluate --run RUN --fresh``
    scores, as a dataset in memory."""
    from .. import Dataset  # noqa: PLC0415

    if not 1 <= scenes <= 100_000:
        raise ValueError(f"scenes: {scenes} must be 1 to 100000")
    with tempfile.TemporaryDirectory(prefix="dsdnet-sim-") as tmp:
        folder = Path(tmp) / "scenes"
        _native.fresh_scenes(os.fspath(run), int(scenes), int(seed), os.fspath(folder))
        return Dataset.load(folder)


def _episodes(task: str, data, motions, joining: str, switch: Dict[str, Any],
              settings: physics.PhysicsSettings, video, video_index: int, progress: bool):
    """Every scene's episode, the simulated and the wall seconds."""
    episodes: List[physics.Episode] = []
    started = time.perf_counter()
    simulated = 0.0
    for i, (scene, motion) in enumerate(zip(data.scenes, motions)):
        factory = _factory(motion, joining, switch)
        recorder = _Recorder(task, _planned(factory)) if video is not None and i == video_index else None
        try:
            episode = physics.run_episode(task, scene, factory, settings, record=recorder)
        finally:
            if recorder is not None:
                recorder.close()
        if recorder is not None and episode.frames:
            save_gif(episode.frames, video)
        episode.frames = []
        episodes.append(episode)
        simulated += episode.steps / settings.rate_hz + settings.settle_s
        if progress:
            print(f"\rexecuted {i + 1}/{len(data.scenes)}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return episodes, simulated, time.perf_counter() - started


def run(run: PathLike, scenes: int = 200, seed: int = 1000, joining: str = "stop",
        switch_at=None, arrive_within: Optional[float] = None, via_within: Optional[float] = None,
        blend: Optional[float] = None, source: str = "photographed",
        out: Optional[PathLike] = None, video: Optional[PathLike] = None, video_index: int = 0,
        settings: Optional[physics.PhysicsSettings] = None, progress: bool = False,
        force: bool = False, data=None, inputs: Optional[np.ndarray] = None) -> Dict[str, Any]:
    """Executes the run's predictions for ``scenes`` fresh scenes of ``seed`` (the ones
    ``dsdnet evaluate --fresh`` scores) in physics with ``joining`` (``stop`` or ``smooth``;
    ``switch_at`` a share or ``"arrive"``, default the task's; with arrival ``arrive_within``
    and ``via_within`` the distances, default the task's; with stop joining ``blend`` the
    overlap of the task's blend zones, ``dmp.Blend``) from ``source`` inputs
    (``photographed`` or ``drawn``); writes ``out`` (``sim.json``: the figures and every
    episode) and, if asked, ``video`` (an animated GIF of episode ``video_index``). Returns
    what ``sim.json`` holds. ``data`` and ``inputs`` (the fresh scenes and their network
    inputs, from :func:`fresh` and an earlier call) spare making them again."""
    from .. import Run  # noqa: PLC0415

    run = Path(run)
    task = _task_of(run)
    settings = settings or physics.PhysicsSettings()
    settings.validate()
    if source not in INPUTS:
        raise ValueError(f"input {source!r}: expected photographed or drawn")
    if joining not in ("stop", "smooth"):
        raise ValueError(f"joining {joining!r}: expected stop or smooth")
    if video is not None and not 0 <= video_index < scenes:
        raise ValueError(f"video index {video_index}: must be below the scene count {scenes}")
    out_path = _check_out(Path(out), force) if out is not None else None
    if video is not None:
        _check_out(Path(video), force, marker=False)
    model = Run(run)
    data = data if data is not None else fresh(run, scenes, seed)
    inputs = inputs if inputs is not None else _inputs(task, data, source, progress)
    motions = model.predict(inputs)
    # The executor options are checked once, before anything runs.
    switch = {"switch_at": switch_at, "arrive_within": arrive_within, "via_within": via_within,
              "blend": blend}
    _factory(motions[0], joining, switch)(settings.gain(task))
    episodes, simulated, wall = _episodes(task, data, motions, joining, switch, settings, video,
                                          video_index, progress)
    result = {
        "format": FORMAT,
        "version": 1,
        "run": os.fspath(run),
        "task": task,
        "scenes": len(data.scenes),
        "seed": seed,
        "input": source,
        "joining": joining,
        "switch_at": switch_at,
        "arrive_within": arrive_within,
        "via_within": via_within,
        "blend": blend,
        "mujoco": MUJOCO_VERSION,
        "settings": {k: getattr(settings, k) for k in settings.__dataclass_fields__},
        "figures": aggregate(task, episodes, simulated, wall),
        "episodes": [e.summary() for e in episodes],
    }
    if out_path is not None:
        tmp = out_path.with_name(f".{out_path.name}.tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, out_path)
    return result


REPORT_TASKS = ("cutting", "pickplace-random")
# The episode each task's video shows (pick-and-place: the first scene with three blocks).
VIDEO_INDEX = {"cutting": 0, "pickplace-random": 2}


def report(reproduce: PathLike, out: PathLike, scenes: int = 200, seed: int = 1000,
           settings: Optional[physics.PhysicsSettings] = None, progress: bool = False,
           force: bool = False) -> str:
    """The physics table of docs/sim.md and README from one ``dsdnet reproduce`` folder: for
    its cutting and pickplace-random DSDNet runs, ``scenes`` fresh scenes executed in physics
    with stop joining and with the task's smooth joining (arrival for cutting, 0.7 for
    pick-and-place), from photographs and from the drawings, the kinematic judge beside.
    Writes ``OUT/TASK-INPUT-JOINING.json``, one video per task (``OUT/sim-TASK.gif``) and
    ``OUT/report.md``; returns the Markdown."""
    root, out = Path(reproduce), Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "report.md").is_file():
        raise ValueError(f"{out}: not empty and not written by dsdnet sim run-report; refusing to write there")
    if out.exists() and any(out.iterdir()) and not force:
        raise ValueError(f"{out}: holds an earlier report (--force to replace it)")
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for task in REPORT_TASKS:
        run_dir = root / task / "runs" / "dsdnet"
        if not (run_dir / "run.json").is_file():
            raise FileNotFoundError(f"{run_dir}: no DSDNet run (dsdnet reproduce --experiment {task} --out {root})")
        data = fresh(run_dir, scenes, seed)
        for source in INPUTS:
            if progress:
                print(f"== {task}: {source} inputs", file=sys.stderr, flush=True)
            inputs = _inputs(task, data, source, progress)
            for joining in ("stop", "smooth"):
                video = out / f"sim-{task}.gif" if (source, joining) == ("photographed", "stop") else None
                results.append(run(run_dir, scenes=scenes, seed=seed, joining=joining, source=source,
                                   out=out / f"{task}-{source}-{joining}.json", video=video,
                                   video_index=VIDEO_INDEX[task], settings=settings, progress=progress,
                                   force=True, data=data, inputs=inputs))
    text = format_table(results) + "\n"
    tmp = out / ".report.md.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out / "report.md")
    return text


def _check_out(path: Path, force: bool, marker: bool = True) -> Path:
    """``path`` may be written: new, or (with ``force``) a file this module wrote."""
    path = path.resolve()
    if path.is_dir():
        raise ValueError(f"{path}: is a folder; name a file")
    if path.exists():
        if not force:
            raise ValueError(f"{path} exists (choose another path, or --force)")
        if marker:
            try:
                ours = json.loads(path.read_text(encoding="utf-8")).get("format") == FORMAT
            except (OSError, ValueError, AttributeError):
                ours = False
            if not ours:
                raise ValueError(f"{path}: not written by dsdnet sim run; refusing to replace it")
    if not path.parent.is_dir():
        raise ValueError(f"{path.parent}: no such folder")
    return path


def _pct(v) -> str:
    return "–" if v is None else f"{v:.2f}"


def format_table(results: Sequence[Dict[str, Any]]) -> str:
    """The physics table (Markdown) of one or more :func:`run` results."""
    rows = ["| task | input | joining | physics: success % | kinematic: success % | mean duration (s) | "
            "failures (count) | tracking max / RMS (task units) | largest boundary jump: position / velocity | sim speed (x real time) |",
            "|---|---|---|---:|---:|---:|---|---|---|---:|"]
    for r in results:
        f = r["figures"]
        rule = r["switch_at"] if r["switch_at"] is not None else "the task's default"
        if r["joining"] != "stop":
            joining = f"smooth ({rule})"
        elif r.get("blend") is not None:
            joining = f"stop, blend zones (overlap {r['blend']:g})"
        else:
            joining = "stop"
        failures = ", ".join(f"{k} {v}" for k, v in f["failures"].items()) or "none"
        rows.append(
            f"| {r['task']} ({f['unit']}) | {r['input']} | {joining} | {_pct(f['success_percent'])} | "
            f"{_pct(f['kinematic_percent'])} | {f['mean_duration_s'] or 0:.2f} | {failures} | "
            f"{f['tracking_max']:.4f} / {f['tracking_rms']:.4f} | "
            f"{f['boundary_position_jump']:.3g} / {f['boundary_velocity_jump']:.3g} | "
            f"{f['real_time_factor'] or 0:.1f} |"
        )
    return "\n".join(rows)
