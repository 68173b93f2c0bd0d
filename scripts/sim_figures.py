"""docs/figures/sim-*.png: a MuJoCo photograph with the predicted motion drawn on it through
the camera, beside the network's input made from it (rectified; for cutting segmented).

    python scripts/sim_figures.py --run cutting=RUN_DIR --run pickplace-random=RUN_DIR \
        [--seed 1000] [--index 0] [--out docs/figures]

Needs the Python package with its sim extra (pip install './python[sim]').
"""

import argparse
from pathlib import Path

import numpy as np
from PIL import Image

import dsdnet
from dsdnet import sim


def figure(task: str, run_dir: str, seed: int, index: int) -> Image.Image:
    run = dsdnet.Run(run_dir)
    scene = sim.scene(task, seed=seed, index=index)
    photo, camera = sim.photograph(task, scene)
    x = sim.network_input(photo, camera, task)
    motion = run.predict(x)[0]
    drawn = sim.overlay(photo, camera, motion.positions, colour=(0, 200, 255), width=3)
    side = x[0] if x.shape[0] == 1 else x.transpose(1, 2, 0)
    side = Image.fromarray(np.ascontiguousarray(side)).convert("RGB")
    scale = photo.shape[0] // side.height
    side = side.resize((side.width * scale, side.height * scale), Image.NEAREST)
    out = Image.new("RGB", (photo.shape[1] + 10 + side.width, photo.shape[0]), (255, 255, 255))
    out.paste(Image.fromarray(drawn), (0, 0))
    out.paste(side, (photo.shape[1] + 10, (photo.shape[0] - side.height) // 2))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", action="append", required=True, help="TASK=RUN_DIR (repeatable)")
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--index", type=int, default=0)
    p.add_argument("--out", default="docs/figures")
    a = p.parse_args()
    for item in a.run:
        task, run_dir = item.split("=", 1)
        path = Path(a.out) / f"sim-{task.split('-')[0]}.png"
        figure(task, run_dir, a.seed, a.index).save(path)
        print(path)


if __name__ == "__main__":
    main()
