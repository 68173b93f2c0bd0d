#!/usr/bin/env python3
"""pydmps 0.2 roll-out throughput, for comparison with `cargo bench -p dmp`.

    python3 scripts/bench_pydmps.py

The shapes of the Rust benchmark: 2 DoF, 20 basis functions, dt 0.015 (66 steps), 15 segments.
pydmps rolls out one DMP at a time, so a batch costs the sum of its members.
"""
import time

import numpy as np
import pydmps.dmp_discrete

dmp = pydmps.dmp_discrete.DMPs_discrete(n_dmps=2, n_bfs=20, ay=np.ones(2) * 7.0, dt=0.015)
dmp.imitate_path(y_des=np.array([[0.1, 0.1, 0.3], [0.0, 1.0, 1.0]]))
reps = 150  # 10 motions of 15 segments
start = time.perf_counter()
for _ in range(reps):
    y, _, _ = dmp.rollout()
elapsed = time.perf_counter() - start
dof_steps = reps * y.shape[0] * y.shape[1]
print(f"pydmps 0.2 rollout: {dof_steps / elapsed / 1e6:.3f} million DoF-steps/s ({elapsed / reps * 1e6:.0f} us per DMP)")
start = time.perf_counter()
for _ in range(50):
    dmp.imitate_path(y_des=np.array([[0.1, 0.1, 0.3], [0.0, 1.0, 1.0]]))
elapsed = time.perf_counter() - start
print(f"pydmps 0.2 fit:     {50 * 66 * 2 / elapsed / 1e6:.3f} million DoF-steps/s ({elapsed / 50 * 1e6:.0f} us per DMP)")
