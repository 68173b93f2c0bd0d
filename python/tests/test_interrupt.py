"""Ctrl-C (SIGINT) during dsdnet.train: KeyboardInterrupt after the epoch in progress is
saved, and resume=True then ends with the bytes of an uninterrupted run; during
dsdnet.generate: KeyboardInterrupt with nothing written. The work runs in a child Python, so
the signal can never reach pytest itself."""

import json
import re
import signal
import subprocess
import sys
import textwrap
import time
import threading

import dsdnet
from test_cli_parity import assert_same_run

EPOCHS = 10
OPTIONS = dict(epochs=EPOCHS, batch_size=16, patience=EPOCHS)

# A child started from a shell without job control (CI's `bash .ci/run` in the background,
# `nohup`) inherits SIGINT as ignored, and Python then installs no handler of its own: the
# child takes Python's default handler back first, so the test is about dsdnet, not the shell.
CHILD = textwrap.dedent("""
    import json, signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import dsdnet
    what, options = sys.argv[1], json.loads(sys.argv[2])
    try:
        getattr(dsdnet, what)(**options)
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
        sys.exit(3)
    print("finished", flush=True)
""")


def test_sigint_stops_training_and_the_run_resumes_exactly(data, workdir):
    out = workdir / "interrupted"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, "train",
         json.dumps(dict(data=str(data.path), out=str(out), **OPTIONS))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines, second_epoch = [], threading.Event()

    def read():
        for line in child.stderr:
            lines.append(line)
            if re.match(r"epoch\s+2\s", line):
                second_epoch.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        # Ctrl-C once epoch 2 is done: training is then well inside its 10 epochs.
        assert second_epoch.wait(timeout=120), "".join(lines)
        child.send_signal(signal.SIGINT)
        child.wait(timeout=120)
        reader.join(timeout=10)
        stdout = child.stdout.read()
    finally:
        child.kill()
    stderr = "".join(lines)
    assert child.returncode == 3 and stdout.strip() == "KeyboardInterrupt", (stdout, stderr)
    stopped = re.search(r"stopped after epoch (\d+); continue with dsdnet.train\(\.\.\., resume=True\)",
                        stderr)
    assert stopped, stderr
    done = int(stopped.group(1))
    assert 2 <= done < EPOCHS
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert state["completed_epochs"] == done and state["stopped"] is None
    assert [r["epoch"] for r in state["history"]] == list(range(1, done + 1))

    resumed = dsdnet.train(data, out, resume=True, **OPTIONS)
    reference = dsdnet.train(data, workdir / "uninterrupted", **OPTIONS)
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert state["completed_epochs"] == EPOCHS
    # Weights, run.json, metrics and curves: the bytes of the uninterrupted run.
    assert_same_run(reference.path, resumed.path)


def test_sigint_stops_generate_with_nothing_written(tmp_path):
    out = tmp_path / "big"
    # 100 000 samples take minutes: the signal comes while they are being made.
    options = dict(task="cutting", count=100_000, out=str(out))
    child = subprocess.Popen([sys.executable, "-c", CHILD, "generate", json.dumps(options)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # generate_to streams into a temporary folder beside `out` (.dsdnet-dataset-*).
        deadline = time.monotonic() + 60
        while not any(tmp_path.iterdir()):
            assert time.monotonic() < deadline and child.poll() is None, child.stderr.read()
            time.sleep(0.01)
        time.sleep(0.2)
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=30)
    finally:
        child.kill()
    assert child.returncode == 3 and stdout.strip() == "KeyboardInterrupt", (stdout, stderr)
    assert list(tmp_path.iterdir()) == []
