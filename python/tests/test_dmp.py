"""dsdnet.dmp against pydmps 0.2: the recorded fixture always, fresh cases when pydmps is
installed, and always under CI=true (the cases of scripts/check_against_pydmps.py)."""

import json
import os
import sys

import numpy as np
import pytest

from conftest import REPO
from dsdnet import dmp

TOL = 1e-9


def rel_err(ours, theirs):
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    assert ours.shape == theirs.shape, (ours.shape, theirs.shape)
    return float(np.max(np.abs(ours - theirs) / np.maximum(1.0, np.abs(theirs)), initial=0.0))


def check_case(path, n_bfs, ay, dt, tau, new_y0, new_goal, ref):
    d = dmp.fit(np.asarray(path), n_bfs, ay, dt)
    assert rel_err(d.goal, ref["goal"]) <= TOL
    assert rel_err(d.w, ref["w"]) <= TOL
    y, dy, ddy = d.rollout(derivatives=True)
    assert rel_err(y, ref["y_track"]) <= TOL
    if "dy_track" in ref:
        assert rel_err(dy, ref["dy_track"]) <= TOL
        assert rel_err(ddy, ref["ddy_track"]) <= TOL
    assert rel_err(d.rollout(tau=tau), ref["y_track_tau"]) <= TOL
    assert rel_err(d.rollout(y0=new_y0, goal=new_goal), ref["y_track_retarget"]) <= TOL


def test_recorded_pydmps_cases_agree():
    with open(REPO / "crates/dmp/tests/fixtures/pydmps02_cases.json") as f:
        cases = json.load(f)["cases"]
    assert len(cases) >= 50
    for c in cases:
        check_case(c["path"], c["n_bfs"], c["ay"], c["dt"], c["tau"], c["new_y0"], c["new_goal"], c)


def test_fresh_cases_agree_with_live_pydmps():
    if os.environ.get("CI") == "true":
        import pydmps  # noqa: F401  (.ci/run installs it: under CI=true this test must run)
    else:
        pytest.importorskip("pydmps")
    sys.path.insert(0, str(REPO / "scripts"))
    from pydmps_reference import make_case, run_case

    rng = np.random.default_rng(1)
    for _ in range(60):
        path, n_bfs, ay, dt, tau, new_y0, new_goal = make_case(rng)
        ref = run_case(path, n_bfs, ay, dt, tau, new_y0, new_goal)
        check_case(path, n_bfs, ay, dt, tau, new_y0, new_goal, ref)


def test_rollout_batch_equals_single_rollouts():
    rng = np.random.default_rng(5)
    b, d, n = 9, 3, 12
    y0, goal = rng.normal(size=(b, d)), rng.normal(size=(b, d))
    w = rng.normal(size=(b, d, n)) * 50
    tau = rng.uniform(0.5, 2.0, size=b)
    out = dmp.rollout_batch(y0, goal, w, tau, n, 25.0, 0.01)
    assert len(out) == b
    for i in range(b):
        single = dmp.Dmp(y0[i], goal[i], w[i], tau[i], ay=25.0, dt=0.01).rollout()
        assert out[i].shape == single.shape == (int(100 / tau[i]), d)
        np.testing.assert_allclose(out[i], single, rtol=0, atol=1e-12)


def test_executor_runs_segments_to_their_goals():
    path = np.stack([np.linspace(0, 1, 50), np.sin(np.linspace(0, 3, 50))], axis=1)
    a = dmp.fit(path, 20, 25.0, 0.01)
    b = dmp.fit(path[::-1].copy(), 20, 25.0, 0.01)
    ex = dmp.Executor([a, b], joining="stop")
    assert ex.count == 2 and ex.segment == 0
    ys = []
    while not ex.finished:
        y, dy, ddy = ex.step(0.01)
        assert y.shape == dy.shape == ddy.shape == (2,)
        ys.append(y)
        assert len(ys) < 10_000
    assert len(ys) == 2 * a.timesteps
    # Stop joining at the DMP's own dt is the offline roll-out of each segment, the second
    # one started where the first one ended (at rest), to the last bit.
    first = a.rollout()
    second = b.rollout(y0=first[-1])
    assert np.array_equal(np.array(ys), np.concatenate([first, second]))
    assert len(ex.boundaries) == 1 and ex.boundaries[0]["segment"] == 1
    ex.restart()
    assert ex.steps == 0 and not ex.finished
    with pytest.raises(ValueError):
        ex.step(float("nan"))
    with pytest.raises(ValueError):
        dmp.Executor([a], joining="jump")


def test_executor_hands_over_on_arrival():
    path = np.stack([np.linspace(0, 1, 50), np.linspace(0, 0.5, 50)], axis=1)
    a = dmp.fit(path, 20, 25.0, 0.01)
    b = dmp.fit(path[::-1].copy(), 20, 25.0, 0.01)

    def steps(ex):
        n = 0
        while not ex.finished:
            ex.step(0.01)
            n += 1
        return n

    stop = steps(dmp.Executor([a, b], joining="stop"))
    near = dmp.Executor([a, b], joining="smooth", switch_at="arrive", arrive_within=0.1)
    assert steps(near) < stop
    assert near.boundaries[0]["velocity_jump"] == 0.0
    # Never within 1e-9: the hand-over waits for the end of the roll-out.
    far = dmp.Executor([a, b], joining="smooth", switch_at="arrive", arrive_within=1e-9)
    assert steps(far) == stop
    with pytest.raises(ValueError, match="arrive_within"):
        dmp.Executor([a, b], joining="smooth", switch_at="arrive")
    with pytest.raises(ValueError, match="arrive"):
        dmp.Executor([a, b], joining="smooth", switch_at="soon")
    with pytest.raises(ValueError, match="arrive_within"):
        dmp.Executor([a, b], joining="smooth", switch_at=0.5, arrive_within=0.1)
    # Via points: `a` rises along DoF 1, so it is one, handed over within 0.1 of its goal;
    # `b` goes down, a stroke, and still waits to arrive within 1e-9.
    via = dmp.Executor([a, b], joining="smooth", switch_at="arrive", arrive_within=1e-9, via=(1, 0.1))
    assert steps(via) < stop
    assert via.boundaries[0]["step"] == near.boundaries[0]["step"]
    with pytest.raises(ValueError, match="down DoF"):
        dmp.Executor([a, b], joining="smooth", switch_at="arrive", arrive_within=0.1, via=(2, 0.1))
    with pytest.raises(ValueError, match="via"):
        dmp.Executor([a, b], joining="smooth", switch_at=0.5, via=(1, 0.1))


def test_bad_dmp_input_raises_value_error():
    good = np.array([[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="non-finite"):
        dmp.fit(np.array([[0.0, np.nan], [1.0, 1.0]]), 5, 25.0, 0.01)
    with pytest.raises(ValueError, match="2 dimension"):
        dmp.fit(np.zeros(5), 5, 25.0, 0.01)
    with pytest.raises(ValueError, match="at least 2 samples"):
        dmp.fit(np.zeros((1, 2)), 5, 25.0, 0.01)
    with pytest.raises(ValueError, match="dt"):
        dmp.fit(good, 5, 25.0, 2.0)
    with pytest.raises(ValueError, match="basis"):
        dmp.fit(good, 0, 25.0, 0.01)
    with pytest.raises(ValueError, match="formulation"):
        dmp.fit(good, 5, 25.0, 0.01, formulation="nope")
    d = dmp.fit(good, 5, 25.0, 0.01)
    with pytest.raises(ValueError, match="tau"):
        d.rollout(tau=-1.0)
    with pytest.raises(ValueError):
        d.rollout(goal=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="shapes do not match"):
        dmp.rollout_batch(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2, 4)), np.ones(3), 4, 25.0, 0.01)
