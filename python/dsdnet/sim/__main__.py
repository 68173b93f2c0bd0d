"""``python -m dsdnet.sim``: photograph a scene, score a run on photographs, or execute its
motions in physics."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .scenes import CameraSettings

TASKS = ("cutting", "pickplace-fixed", "pickplace-random")


def _camera_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--width", type=int, default=640, help="photograph width, pixels (default 640)")
    p.add_argument("--height", type=int, default=480, help="photograph height, pixels (default 480)")
    p.add_argument("--fovy", type=float, default=None, help="vertical field of view, degrees (default: the task's)")
    p.add_argument("--tilt", type=float, default=4.0,
                   help="pick-and-place: degrees off straight down (default 4)")
    p.add_argument("--azimuth", type=float, default=0.0,
                   help="pick-and-place: direction of the tilt, degrees (default 0)")


def _report_args(p: argparse.ArgumentParser, writes: str) -> None:
    p.add_argument("--reproduce", required=True, help="a dsdnet reproduce --experiment all folder")
    p.add_argument("--scenes", type=int, default=200, help="fresh scenes per task (default 200)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the fresh scenes (default 1000)")
    p.add_argument("--out", required=True, help=f"output folder: {writes}")
    p.add_argument("--force", action="store_true", help="replace what an earlier report wrote there")
    p.add_argument("--quiet", action="store_true", help="no progress")


def _settings(a: argparse.Namespace) -> CameraSettings:
    for name in ("width", "height"):
        v = getattr(a, name)
        if not 16 <= v <= 4096:
            raise SystemExit(f"error: --{name} {v}: must be 16 to 4096 pixels")
    if a.fovy is not None and not 1.0 <= a.fovy <= 170.0:
        raise SystemExit(f"error: --fovy {a.fovy}: must be 1 to 170 degrees")
    if not 0.0 <= a.tilt <= 45.0:
        raise SystemExit(f"error: --tilt {a.tilt}: must be 0 to 45 degrees")
    return CameraSettings(width=a.width, height=a.height, fovy_deg=a.fovy, tilt_deg=a.tilt,
                          azimuth_deg=a.azimuth)


def _check_new(path: Path, force: bool) -> None:
    if path.exists() and not force:
        raise SystemExit(f"error: {path} exists (choose another path, or --force)")


def _photo(a: argparse.Namespace) -> int:
    from PIL import Image  # noqa: PLC0415

    from . import network_input, photograph, scene  # noqa: PLC0415

    out = Path(a.out)
    camera_path = Path(a.camera) if a.camera else out.with_suffix(".json")
    for p in (out, camera_path) + ((Path(a.input),) if a.input else ()):
        _check_new(p, a.force)
    s = scene(a.task, a.seed, a.index)
    photo, calib = photograph(a.task, s, _settings(a))
    tmp = out.with_name(f".{out.name}.tmp.png")
    Image.fromarray(photo).save(tmp)
    os.replace(tmp, out)
    tmp = camera_path.with_name(f".{camera_path.name}.tmp")
    tmp.write_text(json.dumps(calib, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, camera_path)
    print(f"{out}: {photo.shape[1]}x{photo.shape[0]} photograph of {a.task} seed {a.seed} scene {a.index}")
    print(f"{camera_path}: its camera's calibration")
    if a.input:
        x = network_input(photo, calib, a.task)
        img = x[0] if x.shape[0] == 1 else x.transpose(1, 2, 0)
        Image.fromarray(img).save(a.input)
        print(f"{a.input}: the network's input, {x.shape[0]}x{x.shape[1]}x{x.shape[2]}")
    return 0


def _evaluate(a: argparse.Namespace) -> int:
    from .evaluate import evaluate, format_table  # noqa: PLC0415

    out = Path(a.out) if a.out else None
    if out is not None and out.exists() and any(out.iterdir()) and not a.force:
        raise SystemExit(f"error: {out} exists and is not empty (choose another folder, or --force)")
    if a.scenes < 1 or a.scenes > 100_000:
        raise SystemExit(f"error: --scenes {a.scenes}: must be 1 to 100000")
    result = evaluate(a.run, scenes=a.scenes, seed=a.seed, out=out, settings=_settings(a),
                      keep_photos=a.keep_photos, progress=not a.quiet)
    print(format_table([result]))
    if out is not None:
        print(f"{out / 'sim.json'}: the figures; {out / 'photos'}: the first photographs")
    return 0


def _report(a: argparse.Namespace) -> int:
    from .evaluate import report  # noqa: PLC0415

    out = Path(a.out)
    if out.exists() and any(out.iterdir()) and not a.force:
        raise SystemExit(f"error: {out} exists and is not empty (choose another folder, or --force)")
    print(report(a.reproduce, scenes=a.scenes, seed=a.seed, out=out, settings=_settings(a),
                 progress=not a.quiet), end="")
    print(f"{out / 'report.md'}: the table")
    return 0


def _switch(value: str):
    if value == "arrive":
        return value
    try:
        share = float(value)
    except ValueError:
        raise SystemExit(f"error: --switch-at {value}: expected a share in (0, 1] or arrive") from None
    return share


def _run(a: argparse.Namespace) -> int:
    from .execute import format_table, run  # noqa: PLC0415
    from .physics import PhysicsSettings  # noqa: PLC0415

    if a.task is not None:
        from .evaluate import _task_of  # noqa: PLC0415

        task = _task_of(Path(a.run))
        if task != a.task:
            raise SystemExit(f"error: --task {a.task}: the run {a.run} was trained on {task}")
    distances = a.arrive_within is not None or a.via_within is not None
    if a.joining == "stop" and (a.switch_at is not None or distances):
        raise SystemExit("error: --switch-at, --arrive-within and --via-within only go with --joining smooth")
    if distances and a.switch_at != "arrive":
        raise SystemExit("error: --arrive-within and --via-within only go with --switch-at arrive")
    if a.blend is not None and a.joining != "stop":
        raise SystemExit("error: --blend only goes with --joining stop")
    settings = PhysicsSettings(rate_hz=a.rate, substeps=a.substeps, settle_s=a.settle,
                               phase_stop_gain=a.phase_stop_gain, executor_step=a.executor_step)
    result = run(a.run, scenes=a.scenes, seed=a.seed, joining=a.joining,
                 switch_at=None if a.switch_at is None else _switch(a.switch_at),
                 arrive_within=a.arrive_within, via_within=a.via_within, blend=a.blend, source=a.input,
                 out=a.out, video=a.video,
                 video_index=a.video_index, settings=settings, progress=not a.quiet, force=a.force)
    print(format_table([result]))
    if a.out:
        print(f"{a.out}: the figures and every episode")
    if a.video:
        print(f"{a.video}: episode {a.video_index}, the predicted path drawn over it")
    return 0


def _run_report(a: argparse.Namespace) -> int:
    from .execute import report  # noqa: PLC0415

    print(report(a.reproduce, a.out, scenes=a.scenes, seed=a.seed, progress=not a.quiet, force=a.force), end="")
    print(f"{Path(a.out) / 'report.md'}: the table")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dsdnet.sim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("photo", help="photograph one scene of a task's dataset")
    p.add_argument("--task", required=True, choices=TASKS)
    p.add_argument("--seed", type=int, default=1, help="the dataset's seed (default 1)")
    p.add_argument("--index", type=int, default=0, help="the scene's index in the dataset (default 0)")
    p.add_argument("--out", required=True, help="the photograph (PNG)")
    p.add_argument("--camera", help="the calibration (JSON; default: OUT with .json)")
    p.add_argument("--input", help="also write the network's input (PNG)")
    p.add_argument("--force", action="store_true", help="replace existing outputs")
    _camera_args(p)
    p.set_defaults(func=_photo)
    e = sub.add_parser("evaluate", help="score a run on photographs of fresh scenes, beside the same scenes drawn")
    e.add_argument("--run", required=True, help="run folder (dsdnet train / reproduce)")
    e.add_argument("--scenes", type=int, default=200, help="fresh scenes (default 200)")
    e.add_argument("--seed", type=int, default=1000, help="seed of the fresh scenes (default 1000, as dsdnet evaluate)")
    e.add_argument("--out", help="output folder: sim.json, the fresh scenes, the first photographs")
    e.add_argument("--keep-photos", type=int, default=4, help="photographs kept in OUT/photos (default 4)")
    e.add_argument("--force", action="store_true", help="replace OUT if it holds files")
    e.add_argument("--quiet", action="store_true", help="no progress")
    _camera_args(e)
    e.set_defaults(func=_evaluate)
    r = sub.add_parser("report", help="the camera table of docs/sim.md from a dsdnet reproduce folder")
    _report_args(r, "report.md and one evaluate folder per task")
    _camera_args(r)
    r.set_defaults(func=_report)
    x = sub.add_parser("run", help="execute a run's predicted motions in MuJoCo physics on fresh scenes and judge them")
    x.add_argument("--run", required=True, help="run folder (dsdnet train / reproduce)")
    x.add_argument("--task", choices=TASKS, help="the run's task (checked against the run)")
    x.add_argument("--scenes", type=int, default=200, help="fresh scenes (default 200)")
    x.add_argument("--seed", type=int, default=1000, help="seed of the fresh scenes (default 1000)")
    x.add_argument("--joining", choices=("stop", "smooth"), default="stop", help="how segments join (default stop)")
    x.add_argument("--switch-at", help="smooth joining: a share of each roll-out in (0, 1], or arrive (default: the task's)")
    x.add_argument("--arrive-within", type=float,
                   help="with --switch-at arrive: the arrival distance, task units (alone: for every segment)")
    x.add_argument("--via-within", type=float,
                   help="with --switch-at arrive: the via points' distance (drawn cutting's up-and-over segments)")
    x.add_argument("--blend", type=float,
                   help="with --joining stop: blend the task's blend zones over this overlap, a share in (0, 1) "
                        "(pick-and-place: the corners above the blocks and the target)")
    x.add_argument("--input", choices=("photographed", "drawn"), default="photographed",
                   help="the network's input: MuJoCo photographs (default) or the drawings")
    x.add_argument("--out", help="sim.json: the figures and every episode")
    x.add_argument("--video", help="an animated GIF of one episode, the predicted path drawn over it")
    x.add_argument("--video-index", type=int, default=0, help="the episode of --video (default 0)")
    x.add_argument("--rate", type=float, default=500.0, help="control rate, Hz (default 500)")
    x.add_argument("--substeps", type=int, default=1, help="physics steps per control step (default 1)")
    x.add_argument("--settle", type=float, default=1.0, help="seconds simulated after the motion (default 1)")
    x.add_argument("--phase-stop-gain", type=float, help="phase stopping per squared task unit (default: the task's)")
    x.add_argument("--executor-step", choices=("dmp", "control"), default="dmp",
                   help="step the executor at the DMP's dt, interpolated (default), or at every control step")
    x.add_argument("--force", action="store_true", help="replace --out / --video if an earlier run wrote them")
    x.add_argument("--quiet", action="store_true", help="no progress")
    x.set_defaults(func=_run)
    y = sub.add_parser("run-report", help="the physics table of docs/sim.md from a dsdnet reproduce folder")
    _report_args(y, "report.md, one sim.json per row, the videos")
    y.set_defaults(func=_run_report)
    a = parser.parse_args(argv)
    try:
        return a.func(a)
    except (ValueError, OSError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
