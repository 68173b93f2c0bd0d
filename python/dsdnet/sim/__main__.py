"""``python -m dsdnet.sim``: photograph a scene, or score a run on photographs."""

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
    r.add_argument("--reproduce", required=True, help="a dsdnet reproduce --experiment all folder")
    r.add_argument("--scenes", type=int, default=200, help="fresh scenes per task (default 200)")
    r.add_argument("--seed", type=int, default=1000, help="seed of the fresh scenes (default 1000)")
    r.add_argument("--out", required=True, help="output folder: report.md and one evaluate folder per task")
    r.add_argument("--force", action="store_true", help="replace what an earlier report wrote there")
    r.add_argument("--quiet", action="store_true", help="no progress")
    _camera_args(r)
    r.set_defaults(func=_report)
    a = parser.parse_args(argv)
    try:
        return a.func(a)
    except (ValueError, OSError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
