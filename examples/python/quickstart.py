#!/usr/bin/env python3
"""dsdnet from Python in one minute: a small cutting dataset, a brief training, one test
image's predicted motion drawn over the image.

    pip install ./python matplotlib
    python examples/python/quickstart.py            # writes quickstart/motion.png

It takes about a minute on 2 cores (the model is far from trained after 5 epochs; train
longer with epochs=... for a motion that cuts well).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import dsdnet  # noqa: E402


def main(out=Path("quickstart")):
    out.mkdir(exist_ok=True)
    data = dsdnet.generate("cutting", 200, seed=1, out=out / "data", force=True)
    print(data, file=sys.stderr)
    run = dsdnet.train(data, out / "run", epochs=5, force=True)
    i = int(data.split["test"][0])
    (motion,) = run.predict(data.images[i])
    summary = dsdnet.evaluate(run)
    print(f"test split: success {100 * summary['success_rate']:.1f} %, "
          f"segment count right {100 * (summary.get('count_accuracy') or 0):.1f} %", file=sys.stderr)

    # A cutting image shows the world window [-0.1, 1.6] x [-0.1, 1.6] (metres, y up; the
    # cuts must reach y = 0): with that extent the motion's (x, y) lands on the image.
    image = data.images[i]
    fig, ax = plt.subplots(figsize=(4, 4))
    ax.imshow(image[0] if image.shape[0] == 1 else image.transpose(1, 2, 0), cmap="gray",
              extent=(-0.1, 1.6, -0.1, 1.6))
    ax.axhline(0.0, color="red", ls="--", lw=1)
    for k, (start, end) in enumerate(motion.segments):
        seg = motion.positions[start:end]
        ax.plot(seg[:, 0], seg[:, 1], lw=2, label=f"segment {k + 1}")
    ax.set_title(f"test sample {i}: {motion.count} segment(s)")
    ax.legend(loc="lower right", fontsize=7)
    fig.savefig(out / "motion.png", dpi=120, bbox_inches="tight")
    print(f"{out / 'motion.png'}: the predicted motion over test image {i}")


if __name__ == "__main__":
    main()
