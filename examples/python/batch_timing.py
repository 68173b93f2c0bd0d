#!/usr/bin/env python3
"""How much faster a batch predicts than single calls, from Python (docs/python.md).

    pip install ./python
    python examples/python/batch_timing.py RUN DATA [--size 64] [--rounds 3]

RUN is a folder `dsdnet train` wrote and DATA a dataset folder of its task. Each round times
`Run(RUN).predict(images)` on `--size` images (best of 10) and the same images as single
calls (best of 5), and prints both, their ratio and the share of CPU time the hypervisor
gave to other guests meanwhile (`/proc/stat`'s steal field, as `dsdnet bench models` prints
it): on a shared VM a round above about 10 % steal says little about the code. Set
RAYON_NUM_THREADS to fix the thread count.
"""

import argparse
import time

import numpy as np

import dsdnet


def best_of(repeats, work):
    """The shortest of `repeats` timings of `work()`, in seconds."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def cpu_ticks():
    """(steal, total) ticks of all CPUs from /proc/stat's `cpu` line, or None off Linux."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in next(l for l in f if l.startswith("cpu ")).split()[1:9]]
    except (OSError, StopIteration, ValueError):
        return None
    return (fields[7], sum(fields)) if len(fields) == 8 else None


def steal_percent(start, end):
    if start is None or end is None or end[1] <= start[1]:
        return 0.0
    return 100.0 * max(end[0] - start[0], 0) / (end[1] - start[1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a folder written by `dsdnet train`")
    parser.add_argument("data", help="a dataset folder of the run's task")
    parser.add_argument("--size", type=int, default=64, help="images in the batch")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.size < 1 or args.rounds < 1:
        parser.error("--size and --rounds must be at least 1")

    run = dsdnet.Run(args.run)
    data = dsdnet.Dataset.load(args.data)
    images = np.ascontiguousarray(data.images[np.arange(args.size) % len(data)])
    run.predict(images)  # warm up: the first batch maps the memory later ones reuse
    print(f"{run.task}, {args.size} images {tuple(images.shape[1:])}")
    for k in range(args.rounds):
        ticks = cpu_ticks()
        batch = best_of(10, lambda: run.predict(images))
        single = best_of(5, lambda: [run.predict(image) for image in images])
        steal = steal_percent(ticks, cpu_ticks())
        print(f"round {k + 1}: batch {batch * 1e3:.1f} ms, {args.size} single calls "
              f"{single * 1e3:.1f} ms, ratio {single / batch:.2f}x, steal {steal:.0f} %")


if __name__ == "__main__":
    main()
