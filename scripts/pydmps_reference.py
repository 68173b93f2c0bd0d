#!/usr/bin/env python3
"""Reference cases from pydmps 0.2 (the DMP library that made the DSDNet paper's labels).

    python3 -m pip install pydmps==0.2 numpy scipy
    python3 scripts/pydmps_reference.py --seed 7 --count 60 --out crates/dmp/tests/fixtures/pydmps02_cases.json

Each case is a random path (some DoFs start where they end, some never move) with random
basis count, gain, time step and tau. The file holds the inputs and pydmps' goal, weights and
roll-outs at tau = 1, at the random tau, and after moving y0/goal by hand.
"""
import argparse
import json

import numpy as np
import pydmps
import pydmps.dmp_discrete

assert pydmps.__version__ if hasattr(pydmps, "__version__") else True

DTS = [0.015, 0.024, 0.005, 0.01, 0.05, 0.003, 0.02, 0.04, 0.0333]


def make_case(rng):
    dofs = int(rng.integers(1, 5))
    samples = int(rng.integers(2, 9))
    scale = float(10 ** rng.uniform(-2, 2))
    path = rng.normal(size=(samples, dofs)) * scale
    for d in range(dofs):
        kind = rng.random()
        if kind < 0.2:  # returns exactly to its start
            path[-1, d] = path[0, d]
        elif kind < 0.3:  # never moves
            path[:, d] = path[0, d]
    n_bfs = int(rng.choice([1, 2, 5, 20, 50, int(rng.integers(1, 101))]))
    ay = float(rng.choice([3.4, 7.0, 15.0, 18.0, 25.0, rng.uniform(1.0, 40.0)]))
    dt = float(rng.choice(DTS + [rng.uniform(0.003, 0.2)]))
    tau = float(rng.uniform(0.5, 2.0))
    new_y0 = path[0] + rng.normal(size=dofs) * scale
    new_goal = path[-1] + rng.normal(size=dofs) * scale
    return path, n_bfs, ay, dt, tau, new_y0, new_goal


def run_case(path, n_bfs, ay, dt, tau, new_y0, new_goal):
    dofs = path.shape[1]
    dmp = pydmps.dmp_discrete.DMPs_discrete(n_dmps=dofs, n_bfs=n_bfs, ay=np.ones(dofs) * ay, dt=dt)
    dmp.imitate_path(y_des=path.T.copy())
    goal = dmp.goal.copy()
    w = dmp.w.copy()
    y1, dy1, ddy1 = dmp.rollout()
    y_tau, _, _ = dmp.rollout(tau=tau)
    dmp.y0 = new_y0.copy()
    dmp.goal = new_goal.copy()
    y_re, _, _ = dmp.rollout()
    return {
        "goal": goal.tolist(),
        "w": w.tolist(),
        "y_track": y1.tolist(),
        "dy_track": dy1.tolist(),
        "ddy_track": ddy1.tolist(),
        "y_track_tau": y_tau.tolist(),
        "y_track_retarget": y_re.tolist(),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--count", type=int, default=60)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = []
    for _ in range(args.count):
        path, n_bfs, ay, dt, tau, new_y0, new_goal = make_case(rng)
        case = {
            "path": path.tolist(),
            "n_bfs": n_bfs,
            "ay": ay,
            "dt": dt,
            "tau": tau,
            "new_y0": new_y0.tolist(),
            "new_goal": new_goal.tolist(),
        }
        case.update(run_case(path, n_bfs, ay, dt, tau, new_y0, new_goal))
        cases.append(case)
    with open(args.out, "w") as f:
        json.dump({"generator": "pydmps 0.2 via scripts/pydmps_reference.py", "seed": args.seed, "cases": cases}, f)


if __name__ == "__main__":
    main()
