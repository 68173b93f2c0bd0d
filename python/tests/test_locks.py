"""One folder, one writer (docs/reliability.md): while a `dsdnet train` process writes a run
folder, `dsdnet.train` (a resume, or a forced restart) and `dsdnet.generate` into that folder
are refused at once with an OSError naming the folder and the process's id, and leave the
folder as it was. The command line is stopped (SIGSTOP) while it holds the folder, so the
test does not depend on the machine's speed."""

import os
import signal
import subprocess
import time

import pytest

import dsdnet


def lock_file(folder):
    """The lock of a folder: `.NAME.dsdnet-lock` beside it."""
    return folder.parent / f".{folder.name}.dsdnet-lock"


def files_of(folder):
    return sorted(
        (str(p.relative_to(folder)), p.read_bytes()) for p in folder.rglob("*") if p.is_file()
    )


def wait_until_writing(child, folder, timeout=60.0):
    """Waits until `child` holds `folder`'s lock and has written its run.json."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        assert child.poll() is None, child.stderr.read()
        try:
            holder = int(lock_file(folder).read_text().strip() or 0)
        except (OSError, ValueError):
            holder = 0
        if holder == child.pid and (folder / "run.json").is_file():
            return
        time.sleep(0.005)
    pytest.fail(f"dsdnet train never started writing {folder}")


def test_train_and_generate_are_refused_while_the_command_line_trains(cli, data, workdir):
    out = workdir / "locked-run"
    child = subprocess.Popen(
        [cli, "train", "--data", str(data.path), "--out", str(out), "--epochs", "200",
         "--batch-size", "16"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until_writing(child, out)
        os.kill(child.pid, signal.SIGSTOP)
        before = files_of(out)
        message = (rf"{out}: another dsdnet process \(pid {child.pid}\) is writing this folder;"
                   r" a folder has one writer at a time")
        start = time.monotonic()
        with pytest.raises(OSError, match=message):
            dsdnet.train(data, out, resume=True, epochs=200, batch_size=16)
        with pytest.raises(OSError, match=message):
            dsdnet.train(data, out, epochs=2, force=True)
        with pytest.raises(OSError, match=message):
            dsdnet.generate("cutting", 4, out=out, force=True)
        assert time.monotonic() - start < 10
        assert files_of(out) == before
    finally:
        child.kill()
        child.wait()
