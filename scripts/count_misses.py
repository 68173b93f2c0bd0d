"""Where a cutting run's segment count goes wrong: every fresh scene whose predicted count
differs from the truth, with the object's width, its distance to the nearest count boundary
(in object units and in pixels of the 100 x 100 input) and the first cut's x as predicted and
as planned, which tells whether the count head and the segment heads agree.

    python scripts/count_misses.py --run reproduce/cutting/runs/dsdnet --scenes 1000 --seed 2000

Needs the Python package (`pip install ./python`). The count of cuts is
floor((width - side_padding) / spacing), so a boundary lies at side_padding + k * spacing; the
first cut sits at side_padding / 2 plus half of what the cuts leave over, so just above a
boundary it is near side_padding / 2 and just below it near (side_padding + spacing) / 2.
"""

import argparse
import math
import sys

import numpy as np

import dsdnet
from dsdnet.sim.execute import fresh

# The cutting images show the window [-0.1, 1.6] in 100 pixels (docs/tasks.md).
UNITS_PER_PIXEL = 1.7 / 100


def misses(run_dir: str, scenes: int, seed: int):
    """One row per scene with a wrong count, and the scene count."""
    run = dsdnet.Run(run_dir)
    data = fresh(run_dir, scenes, seed)
    world = data.manifest["spec"]["world"]
    spacing, padding = world["spacing"], world["side_padding"]
    motions = run.predict(np.ascontiguousarray(data.images))
    rows = []
    for i, m in enumerate(motions):
        true = int(data.labels["seg_count"][i])
        if m.count == true:
            continue
        width = float(data.scenes[i]["width"])
        k = round((width - padding) / spacing)
        off = width - (padding + k * spacing)
        x0_pred, x0_true = float(m.y0[0, 0]), float(data.labels["seg_y0"][i, 0, 0])
        # The first cut predicted on the side of the boundary the count says.
        near_low = abs(x0_pred - padding / 2) < abs(x0_pred - (padding + spacing) / 2)
        agree = near_low == (m.count > true)
        rows.append((i, true, m.count, width, off, off / UNITS_PER_PIXEL, x0_pred, x0_true, agree))
    return rows, len(motions)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True)
    p.add_argument("--scenes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=2000)
    a = p.parse_args()
    rows, total = misses(a.run, a.scenes, a.seed)
    print("| scene | true n | predicted n | width | from the boundary (units / px) | first cut x predicted / planned | count and segments agree |")
    print("|---:|---:|---:|---:|---|---|---|")
    for i, t, n, w, off, px, xp, xt, agree in rows:
        print(f"| {i} | {t} | {n} | {w:.4f} | {off:+.4f} / {px:+.2f} | {xp:.3f} / {xt:.3f} | {'yes' if agree else 'no'} |")
    worst = max((abs(r[5]) for r in rows), default=math.nan)
    agreeing = sum(r[8] for r in rows)
    print(f"\n{len(rows)} of {total} scenes with a wrong count ({100 * (1 - len(rows) / total):.2f} % right); "
          f"the farthest {worst:.2f} px from a count boundary; count and segments agree on {agreeing}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
