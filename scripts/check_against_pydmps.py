#!/usr/bin/env python3
"""Live check: fresh random cases through `dsdnet dmp fit/rollout` against pydmps 0.2.

    python3 -m pip install pydmps==0.2 numpy scipy
    cargo build --release -p dsdnet
    python3 scripts/check_against_pydmps.py --seed 1 --count 200

Prints the largest relative error of goal, weights and each roll-out (tau = 1, random tau,
moved y0/goal) and exits 1 if any exceeds 1e-9 (relative to max(1, |pydmps value|)).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from pydmps_reference import make_case, run_case  # noqa: E402

TOL = 1e-9


def rel_err(ours, theirs):
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    if ours.shape != theirs.shape:
        return float("inf")
    return float(np.max(np.abs(ours - theirs) / np.maximum(1.0, np.abs(theirs)), initial=0.0))


def positions(path, dofs):
    with open(path) as f:
        rows = list(csv.reader(f))[1:]
    return np.array([[float(v) for v in r[-dofs:]] for r in rows])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--bin", default="target/release/dsdnet")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    worst = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.count):
            path, n_bfs, ay, dt, tau, new_y0, new_goal = make_case(rng)
            ref = run_case(path, n_bfs, ay, dt, tau, new_y0, new_goal)
            dofs = path.shape[1]
            p_csv, p_json = os.path.join(tmp, "p.csv"), os.path.join(tmp, "p.json")
            with open(p_csv, "w") as f:
                f.write(",".join(f"d{k}" for k in range(dofs)) + "\n")
                for row in path:
                    f.write(",".join(repr(float(v)) for v in row) + "\n")
            subprocess.run([args.bin, "dmp", "fit", "--path", p_csv, "--n-bfs", str(n_bfs),
                            "--ay", repr(ay), "--dt", repr(dt), "--out", p_json],
                           check=True, capture_output=True)
            with open(p_json) as f:
                params = json.load(f)
            errs = {"goal": rel_err(params["goal"], ref["goal"]), "w": rel_err(params["w"], ref["w"])}
            for key, extra in [("y_track", []), ("y_track_tau", ["--tau", repr(tau)]),
                               ("y_track_retarget", ["--y0", ",".join(map(repr, map(float, new_y0))),
                                                     "--goal", ",".join(map(repr, map(float, new_goal)))])]:
                t_csv = os.path.join(tmp, "t.csv")
                subprocess.run([args.bin, "dmp", "rollout", "--params", p_json, "--out", t_csv] + extra,
                               check=True, capture_output=True)
                errs[key] = rel_err(positions(t_csv, dofs), ref[key])
            for k, v in errs.items():
                worst[k] = max(worst.get(k, 0.0), v)
    print(f"{args.count} random cases (seed {args.seed}); largest relative error:")
    for k, v in worst.items():
        print(f"  {k:<18} {v:.3e}")
    bad = [k for k, v in worst.items() if not v <= TOL]
    if bad:
        print(f"FAIL: above {TOL}: {', '.join(bad)}")
        return 1
    print(f"OK: all within {TOL}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
