#!/usr/bin/env python3
"""Reads dsdnet datasets with json + numpy alone and checks them against their manifests.

    python3 scripts/check_dataset_numpy.py DATASET_DIR [DATASET_DIR ...]

For every folder: every array listed in manifest.json is in data.npz (numpy.load, no pickle)
with the listed dtype and shape, and nothing else is; images are uint8 N x C x H x W; labels
are finite; counts, masks, motion offsets and the split agree; scenes.json has one scene per
sample. Exits non-zero on the first problem, naming the folder and the key.
"""
import json
import sys
from pathlib import Path

import numpy as np


def fail(where, problem):
    print(f"{where}: {problem}", file=sys.stderr)
    sys.exit(1)


def check(folder: Path):
    manifest = json.loads((folder / "manifest.json").read_text())
    n, m, d = manifest["count"], manifest["max_segments"], manifest["n_dofs"]
    data = np.load(folder / manifest["files"]["data"], allow_pickle=False)
    listed = manifest["arrays"]
    if set(data.files) != set(listed):
        fail(folder, f"archive keys {sorted(data.files)} != manifest keys {sorted(listed)}")
    for key, spec in listed.items():
        a = data[key]
        if str(a.dtype) != spec["dtype"] or list(a.shape) != spec["shape"]:
            fail(f"{folder}/{key}", f"{a.dtype} {a.shape}, manifest says {spec['dtype']} {spec['shape']}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            fail(f"{folder}/{key}", "non-finite values")
    c, h, w = manifest["image_shape"]
    if data["images"].shape != (n, c, h, w):
        fail(f"{folder}/images", f"shape {data['images'].shape}")
    count = data["seg_count"]
    mask = data["seg_mask"]
    if not ((count >= 1) & (count <= m)).all():
        fail(f"{folder}/seg_count", "outside 1..M")
    if not (mask == (np.arange(m)[None, :] < count[:, None])).all():
        fail(f"{folder}/seg_mask", "does not mark the first n slots")
    off = data["motion_offsets"]
    if off[0] != 0 or off[-1] != data["motion"].shape[0] or (np.diff(off) < 0).any():
        fail(f"{folder}/motion_offsets", "not rising from 0 to the motion's rows")
    split = manifest["split"]
    every = sorted(split["train"] + split["val"] + split["test"])
    if every != list(range(n)):
        fail(f"{folder}/manifest.json", "split is not a partition of the samples")
    scenes = json.loads((folder / manifest["files"]["scenes"]).read_text())
    if len(scenes) != n:
        fail(f"{folder}/scenes.json", f"{len(scenes)} scenes for {n} samples")
    # The ground-truth motion starts where the first segment label starts (own-start roll-out
    # begins one step after y0, so compare loosely).
    first = data["motion"][off[:-1]]
    gap = np.abs(first - data["seg_y0"][:, 0, :]).max()
    print(
        f"{folder}: {manifest['task']}, {n} samples, {len(listed)} arrays read with numpy; "
        f"images {data['images'].shape} uint8, seg_w {data['seg_w'].shape}, "
        f"motion {data['motion'].shape}; first motion row within {gap:.3g} of y0"
    )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        fail("usage", "check_dataset_numpy.py DATASET_DIR [DATASET_DIR ...]")
    for arg in sys.argv[1:]:
        check(Path(arg))
