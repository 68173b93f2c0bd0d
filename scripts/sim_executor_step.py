"""Ground-truth cutting motions executed in physics with the executor stepped at the DMP's dt
(interpolated onto the control ticks) and at the control rate: how many cuts reach depth.

    python scripts/sim_executor_step.py --count 20 --seed 11

Needs the Python package with its sim extra (docs/sim.md) and the dsdnet binary's dataset
generator (``dsdnet.generate``)."""

import argparse
import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "osmesa")

import dsdnet  # noqa: E402
from dsdnet.sim import physics  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=20, help="scenes (default 20)")
    p.add_argument("--seed", type=int, default=11, help="the dataset's seed (default 11)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = dsdnet.generate("cutting", a.count, seed=a.seed, out=os.path.join(tmp, "cutting"))
    config = data.manifest["spec"]["dmps"]["segment"]
    for step in ("dmp", "control"):
        settings = physics.PhysicsSettings(executor_step=step)
        passed = total = 0
        for i, scene in enumerate(data.scenes):
            e = physics.run_episode("cutting", scene, physics.ground_truth_executor(data.labels, i, config),
                                    settings)
            passed += sum(e.passed)
            total += len(e.passed)
        print(f"executor step {step}: {passed} of {total} ground-truth cuts reach depth")


if __name__ == "__main__":
    main()
