"""The rules of a request live in the library, so Python and the command line refuse the
same requests with the same message (issue 41)."""

import json
import subprocess

import pytest

import dsdnet


def test_a_view_without_fresh_scenes_is_refused_as_the_command_line_refuses_it(run, workdir, cli):
    # Before: the test split was scored as drawn and the file said "jpeg".
    out = workdir / "view-without-fresh.json"
    with pytest.raises(ValueError) as python:
        dsdnet.evaluate(run, view="jpeg", out=out)
    assert "give fresh (--fresh N)" in str(python.value)
    assert not out.exists()
    cli = subprocess.run([cli, "evaluate", "--run", str(run.path), "--view", "jpeg",
                          "--out", str(out)], capture_output=True, text=True)
    assert cli.returncode != 0 and not out.exists()
    assert str(python.value) in cli.stderr, (python.value, cli.stderr)
    # With fresh scenes the view is taken and recorded.
    summary = dsdnet.evaluate(run, fresh=2, view="jpeg", out=out)
    assert summary["samples"] == 2
    assert json.loads(out.read_text())["fresh_view"] == "jpeg"


def test_an_unknown_joining_gets_the_names_message(run, data):
    (motion,) = run.predict(data.images[0])
    with pytest.raises(ValueError, match=r"unknown joining 'jump' \(expected stop or smooth\)"):
        motion.executor("jump")


def test_resuming_with_more_epochs_extends_the_run_and_another_flag_is_refused(data, workdir):
    out = workdir / "resumed"
    dsdnet.train(data, out, epochs=1, batch_size=16)
    with pytest.raises(ValueError, match=r"lr \(--lr\) 0.5 differs from the stored run's"):
        dsdnet.train(data, out, epochs=2, batch_size=16, lr=0.5, resume=True)
    dsdnet.train(data, out, epochs=2, resume=True)
    stored = json.loads((out / "run.json").read_text())
    assert stored["train"]["epochs"] == 2
    assert stored["changes"] == [{"setting": "epochs", "from": 1, "to": 2, "after_epoch": 1}]
    assert len((out / "metrics.csv").read_text().splitlines()) == 3
