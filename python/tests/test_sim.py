"""The camera path: MuJoCo photographs of the task worlds' scenes, rectified (and for
cutting segmented) into the network's input, and predicted on. Needs the sim extra
(mujoco 3.17.0) and a headless OpenGL (MUJOCO_GL=osmesa with libosmesa6); CI installs both,
and under CI=true a missing MuJoCo fails these tests instead of skipping them."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import dsdnet

# MuJoCo picks its OpenGL when it is first imported: headless unless told otherwise.
os.environ.setdefault("MUJOCO_GL", "osmesa")

if os.environ.get("CI") == "true":
    import mujoco  # noqa: F401  (CI must run these tests)
else:
    pytest.importorskip("mujoco")

from dsdnet import sim  # noqa: E402

# Map point -> canonical pixel of the pick-and-place frame (150 px for 100 map units, y up).
def _pixel(x, y):
    return np.array([x * 1.5 - 0.5, (100.0 - y) * 1.5 - 0.5])


def _classify(x):
    """Each canonical pixel's nearest reference colour after dividing by the table's level."""
    rgb = x.transpose(1, 2, 0).astype(float)
    table = np.median(rgb.reshape(-1, 3), axis=0)
    norm = np.clip(rgb / table * 255.0, 0, 255)
    refs = {"table": (255, 255, 255), "red": (255, 0, 0), "yellow": (191, 191, 0),
            "blue": (0, 0, 255), "target": (191, 0, 191)}
    names = list(refs)
    d = np.stack([np.linalg.norm(norm - np.array(refs[n]), axis=2) for n in names])
    return np.array(names)[d.argmin(axis=0)]


def test_pickplace_photograph_puts_blocks_where_the_scene_does():
    scene = sim.scene("pickplace-random", seed=1, index=0)
    photo, camera = sim.photograph("pickplace-random", scene)
    assert photo.shape == (480, 640, 3) and photo.dtype == np.uint8
    x = sim.network_input(photo, camera, "pickplace-random")
    assert x.shape == (3, 150, 150)
    labels = _classify(x)
    for block in scene["blocks"]:
        rows, cols = np.nonzero(labels == block["color"])
        assert len(rows) > 20, block
        centre = _pixel(block["corner"][0] + 3.0, block["corner"][1] + 3.0)
        got = np.array([cols.mean(), rows.mean()])
        assert np.abs(got - centre).max() < 1.5, (block, got, centre)
    rows, cols = np.nonzero(labels == "target")
    got = np.array([cols.mean(), rows.mean()])
    # The disc lies on the table, a block below the blocks' tops: it is read from the table's
    # own rectification, in its place.
    assert np.abs(got - _pixel(*scene["target"])).max() < 1.5, (got, scene["target"])
    # A block's shaded sides are not keyed as the block: its colour covers its top only.
    for block in scene["blocks"]:
        rows, cols = np.nonzero(labels == block["color"])
        assert 0.8 * 81 <= len(rows) <= 1.25 * 81, (block, len(rows))


def test_cutting_silhouette_matches_the_outline_and_predicts(run, data):
    scene = data.scenes[0]
    photo, camera = sim.photograph("cutting", scene)
    x = sim.network_input(photo, camera, "cutting")
    assert x.shape == (1, 100, 100)
    drawn = data.images[0]
    a, b = x[0] >= 128, drawn[0] >= 128
    iou = (a & b).sum() / (a | b).sum()
    assert iou > 0.97, iou
    motion = run.predict(x)[0]
    assert motion.positions.shape[1] == 2 and np.isfinite(motion.positions).all()


def test_one_pickplace_prediction_runs(workdir):
    data = dsdnet.generate("pickplace-random", 12, seed=4, out=workdir / "pp12")
    run = dsdnet.train(data, workdir / "pp-run", epochs=1, batch_size=8)
    photo, camera = sim.photograph("pickplace-random", data.scenes[0])
    motion = run.predict(sim.network_input(photo, camera, "pickplace-random"))[0]
    assert motion.positions.shape[1] == 4 and np.isfinite(motion.positions).all()


def test_evaluate_scores_photographs_beside_drawings(run, workdir):
    out = workdir / "sim-eval"
    result = sim.evaluate(run.path, scenes=3, seed=5, out=out, keep_photos=1)
    assert json.loads((out / "sim.json").read_text()) == json.loads(json.dumps(result))
    assert result["photographed"]["total"] == result["drawn"]["total"] > 0
    assert (out / "photos" / "0000.png").is_file() and (out / "inputs.npy").is_file()
    # The same scenes dsdnet evaluate --fresh scores.
    fresh = dsdnet.evaluate(run.path, fresh=3, seed=5)
    assert fresh["successes"] == result["drawn"]["successes"]
    # A folder that dsdnet.sim did not write is never replaced.
    other = workdir / "someone-elses"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not written by dsdnet.sim"):
        sim.evaluate(run.path, scenes=1, out=other)
    assert (other / "notes.txt").read_text() == "mine"


def test_bad_calibrations_and_no_view_are_clear_errors():
    scene = sim.scene("pickplace-random", seed=1, index=0)
    photo, camera = sim.photograph("pickplace-random", scene)
    bad = json.loads(json.dumps(camera))
    bad["intrinsics"]["fx"] = -1.0
    with pytest.raises(ValueError, match="intrinsics.fx"):
        sim.network_input(photo, bad, "pickplace-random")
    missing = {k: v for k, v in camera.items() if k != "pose"}
    with pytest.raises(ValueError, match="pose"):
        sim.network_input(photo, missing, "pickplace-random")
    narrow = json.loads(json.dumps(camera))
    narrow["intrinsics"]["fx"] *= 4
    narrow["intrinsics"]["fy"] *= 4
    with pytest.raises(ValueError, match="does not see the task's frame"):
        sim.network_input(photo, narrow, "pickplace-random")
    with pytest.raises(ValueError, match="calibration is for"):
        sim.network_input(photo[:100], camera, "pickplace-random")


def test_no_gl_is_one_clear_error(tmp_path):
    env = dict(os.environ, MUJOCO_GL="no-such-gl")
    r = subprocess.run(
        [sys.executable, "-m", "dsdnet.sim", "photo", "--task", "cutting", "--out", str(tmp_path / "p.png")],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 1, r
    assert r.stderr.startswith("error: MuJoCo could not start"), r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "p.png").exists()


def test_dsdnet_sim_runs_this_package(tmp_path):
    from conftest import dsdnet_binary

    binary = dsdnet_binary()
    if binary is None:
        if os.environ.get("CI") == "true":
            raise AssertionError("no dsdnet binary (DSDNET_BIN) under CI")
        pytest.skip("no dsdnet binary")
    env = dict(os.environ, DSDNET_PYTHON=sys.executable)
    out = tmp_path / "photo.png"
    r = subprocess.run(
        [binary, "sim", "photo", "--task", "pickplace-random", "--seed", "2", "--index", "3",
         "--out", str(out), "--input", str(tmp_path / "input.png")],
        env=env, capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    camera = json.loads((tmp_path / "photo.json").read_text())
    assert camera["image_size"] == [480, 640]
    from PIL import Image

    assert Image.open(out).size == (640, 480)
    assert Image.open(tmp_path / "input.png").size == (150, 150)
    # The same scene as the dataset dsdnet generate makes.
    assert sim.scene("pickplace-random", 2, 3) == json.loads(
        json.dumps(dsdnet.generate("pickplace-random", 4, seed=2).scenes[3]))
    # A second photo onto the same path is refused without --force.
    r = subprocess.run([binary, "sim", "photo", "--task", "cutting", "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "exists" in r.stderr
