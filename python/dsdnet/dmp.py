"""Discrete DMPs in f64: fit a path, roll out (alone or in batches), run segments online.

The default formulation ``pydmps`` reproduces pydmps 0.2 (which made the DSDNet paper's
labels) to 1e-9; ``robust`` fixes its numerical weak points (docs/dmp.md).

    import numpy as np
    from dsdnet import dmp
    path = np.array([[0.1, 0.0], [0.1, 1.0], [0.3, 1.0]])
    d = dmp.fit(path, n_bfs=20, ay=7.0, dt=0.015)
    y = d.rollout()                       # (66, 2)
"""

from ._native import Dmp, Executor, fit, rollout_batch

__all__ = ["Dmp", "Executor", "fit", "rollout_batch"]
