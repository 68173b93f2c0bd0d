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

# One online step (pydmps' `step`, the closed-loop API) for 2, 4 and 7 DoF with 50 basis
# functions at dt 0.01, beside `cargo bench -p dmp --bench executor`.
for dofs in (2, 4, 7):
    online = pydmps.dmp_discrete.DMPs_discrete(n_dmps=dofs, n_bfs=50, ay=np.ones(dofs) * 25.0, dt=0.01)
    online.w = np.random.default_rng(0).uniform(-10, 10, (dofs, 50))
    online.y0 = np.zeros(dofs)
    online.goal = np.ones(dofs)
    online.reset_state()
    steps = 20_000
    start = time.perf_counter()
    for k in range(steps):
        if k % 100 == 0:
            online.reset_state()
        online.step(error=0.0)
    elapsed = time.perf_counter() - start
    print(f"pydmps 0.2 step, {dofs} DoF, 50 bf: {elapsed / steps * 1e9:.0f} ns per step")
