"""Motions executed in MuJoCo physics (dsdnet.sim.physics): one block placed and every cut
reaching depth with the ground-truth motion, arrival joining, and the failure classes of
motions that cannot run. Needs the sim extra; under CI=true a missing MuJoCo fails these
tests instead of skipping them."""

import json
import os

import numpy as np
import pytest

import dsdnet

os.environ.setdefault("MUJOCO_GL", "osmesa")

if os.environ.get("CI") == "true":
    import mujoco  # noqa: F401  (CI must run these tests)
else:
    pytest.importorskip("mujoco")

from dsdnet.sim import execute, physics  # noqa: E402


@pytest.fixture(scope="module")
def blocks(workdir):
    # Sample i has 1 + i % 3 blocks: sample 0 has one.
    return dsdnet.generate("pickplace-random", 3, seed=4, out=workdir / "pp3-physics")


def _truth(data, index, **options):
    config = data.manifest["spec"]["dmps"]["segment"]
    return physics.ground_truth_executor(data.labels, index, config, **options)


def test_the_ground_truth_places_one_block(blocks):
    scene = blocks.scenes[0]
    assert len(scene["blocks"]) == 1
    e = physics.run_episode("pickplace-random", scene, _truth(blocks, 0))
    assert e.outcome == "done"
    assert e.passed == [True] and e.failures == [None] and e.kinematic == [True]
    # The gantry follows the command within a few millimetres (map units are centimetres).
    assert e.tracking_max < 1.0, e.tracking_max
    assert e.duration_s > 5.0


def test_blend_zones_place_the_blocks_in_less_time(blocks):
    # Sample 2 has three blocks: 12 corners above them and the target blend, the grasps and
    # releases stay stops.
    scene = blocks.scenes[2]
    stop = physics.run_episode("pickplace-random", scene, _truth(blocks, 2))
    blend = physics.run_episode("pickplace-random", scene, _truth(blocks, 2, blend=(0.5, 2, 25.0)))
    assert stop.passed == [True] * 3 and blend.passed == [True] * 3, blend.failures
    assert blend.duration_s < 0.9 * stop.duration_s, (blend.duration_s, stop.duration_s)
    assert blend.boundary_position_jump < 0.05, blend.boundary_position_jump
    with pytest.raises(ValueError, match="blend"):
        _truth(blocks, 2, joining="smooth", blend=(0.5, 2, 25.0))(0.0)
    with pytest.raises(ValueError, match="overlap"):
        _truth(blocks, 2, blend=(1.5, 2, 25.0))(0.0)


def test_the_ground_truth_cuts_reach_depth_and_a_shallow_motion_does_not(data):
    scene = data.scenes[0]
    e = physics.run_episode("cutting", scene, _truth(data, 0))
    assert e.outcome == "done"
    assert all(e.passed) and len(e.passed) == len(scene["cut_x"])
    # Every stroke's bottom: the blade touched the depth plate near each cut.
    shallow = {k: v.copy() for k, v in data.labels.items()}
    shallow["seg_goal"][0, :, 1] += 0.05
    shallow["seg_y0"][0, :, 1] += 0.05
    config = data.manifest["spec"]["dmps"]["segment"]
    e = physics.run_episode("cutting", scene, physics.ground_truth_executor(shallow, 0, config))
    assert not any(e.passed)
    assert set(e.failures) == {"short-of-depth"}, e.failures


def test_arrival_joining_keeps_the_cut_and_is_continuous(data):
    scene = data.scenes[1]
    stop = physics.run_episode("cutting", scene, _truth(data, 1))
    arrive = physics.run_episode(
        "cutting", scene, _truth(data, 1, joining="smooth", switch_at="arrive", arrive_within=0.01))
    assert all(arrive.passed), arrive.failures
    assert arrive.boundary_position_jump == 0.0 and arrive.boundary_velocity_jump == 0.0
    assert stop.boundary_velocity_jump > 0.0
    # The ground truth ends its strokes 0.004-0.006 from their goals: arrival within 0.01
    # comes at most a DMP step early, never later than the end of a roll-out.
    assert arrive.duration_s <= stop.duration_s
    # The task's default: the up-and-over segments are via points, passed within the
    # judge's position tolerance (0.1): every cut is still reached, in less time.
    via = physics.run_episode("cutting", scene, _truth(data, 1, joining="smooth", switch_at="arrive",
                                                       arrive_within=0.01, via=(1, 0.1)))
    assert all(via.passed), via.failures
    assert via.boundary_velocity_jump == 0.0
    assert via.duration_s < arrive.duration_s - 0.2, (via.duration_s, arrive.duration_s)


def test_motions_that_cannot_run_are_outcomes_not_errors(blocks):
    config = blocks.manifest["spec"]["dmps"]["segment"]
    away = {k: v.copy() for k, v in blocks.labels.items()}
    away["seg_goal"][0, 1:, 0] += 500.0  # off the table after the first segment
    e = physics.run_episode("pickplace-random", blocks.scenes[0],
                            physics.ground_truth_executor(away, 0, config))
    assert e.outcome == "left-table" and e.failures == ["left-table"]
    broken = {k: v.copy() for k, v in blocks.labels.items()}
    broken["seg_w"][0, 2, 1, 0] = np.nan
    e = physics.run_episode("pickplace-random", blocks.scenes[0],
                            physics.ground_truth_executor(broken, 0, config))
    assert e.outcome == "invalid-motion" and e.failures == ["invalid-motion"]
    empty = dict(blocks.scenes[0], blocks=[])
    e = physics.run_episode("pickplace-random", empty, _truth(blocks, 0))
    assert e.outcome == "no-block" and e.passed == []


def test_run_writes_the_physics_table_and_never_replaces_other_files(run, workdir):
    out = workdir / "physics.json"
    result = execute.run(run.path, scenes=2, seed=5, source="drawn", out=out)
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    f = result["figures"]
    assert f["total"] == sum(len(e["passed"]) for e in result["episodes"]) > 0
    assert 0.0 <= f["success_percent"] <= 100.0 and f["real_time_factor"] > 0
    table = execute.format_table([result])
    assert "| cutting (cuts) | drawn | stop |" in table
    blended = execute.run(run.path, scenes=1, seed=5, source="drawn", blend=0.4)
    assert blended["blend"] == 0.4
    assert "stop, blend zones (overlap 0.4)" in execute.format_table([blended])
    with pytest.raises(ValueError, match="stop joining"):
        execute.run(run.path, scenes=1, seed=5, source="drawn", joining="smooth", blend=0.4)
    mine = workdir / "mine.json"
    mine.write_text('{"notes": 1}')
    with pytest.raises(ValueError, match="not written by dsdnet sim run"):
        execute.run(run.path, scenes=1, source="drawn", out=mine, force=True)
    assert mine.read_text() == '{"notes": 1}'
    with pytest.raises(ValueError, match="exists"):
        execute.run(run.path, scenes=1, source="drawn", out=out)


def test_evaluate_takes_arrival_joining_as_the_command_line_does(run):
    s = dsdnet.evaluate(run.path, fresh=2, seed=5, joining="smooth", switch_at="arrive",
                        arrive_within=0.02)
    assert s["motion"]["boundary_velocity_jump_max"] == 0.0
    with pytest.raises(ValueError, match="arrive_within"):
        dsdnet.evaluate(run.path, fresh=2, joining="smooth", switch_at=0.5, arrive_within=0.02)
