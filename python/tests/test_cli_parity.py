"""dsdnet.generate and dsdnet.train write the command line's bytes: the same call through
the binary (DSDNET_BIN) and through Python gives the same files.

What may differ, and only that: the `seconds` an epoch took (metrics.csv's column and
checkpoint/state.json's history) and burn's checkpoint records (checkpoint/*.bpk), which
carry parameter ids drawn afresh in every process (two runs of the binary differ there
too); a resumed run's weights are compared in test_interrupt.py instead.
"""

import csv
import json
import subprocess
from pathlib import Path

import dsdnet


def files_of(root):
    """Every file under `root`, by its path relative to `root`."""
    root = Path(root)
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*")) if p.is_file()}


def run_cli(cli, *args):
    r = subprocess.run([cli, *map(str, args)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return r


def assert_same_dataset(cli_dir, py_dir):
    cli_files, py_files = files_of(cli_dir), files_of(py_dir)
    assert sorted(cli_files) == sorted(py_files)
    assert {"manifest.json", "data.npz", "scenes.json"} <= set(cli_files)
    for name, path in cli_files.items():
        assert path.read_bytes() == py_files[name].read_bytes(), name


def without_seconds(path):
    """metrics.csv without its `seconds` column."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    drop = rows[0].index("seconds")
    return [r[:drop] + r[drop + 1:] for r in rows]


def state_without_seconds(path):
    state = json.loads(Path(path).read_text())
    for row in state["history"]:
        assert row.pop("seconds") >= 0.0
    return state


def assert_same_run(cli_dir, py_dir):
    cli_files, py_files = files_of(cli_dir), files_of(py_dir)
    assert sorted(cli_files) == sorted(py_files)
    for name in ("run.json", "best.safetensors", "last.safetensors", "metrics.csv",
                 "curves.png", "checkpoint/state.json"):
        assert name in cli_files, name
    for name, path in cli_files.items():
        other = py_files[name]
        if name == "metrics.csv":
            assert without_seconds(path) == without_seconds(other)
        elif name == "checkpoint/state.json":
            assert state_without_seconds(path) == state_without_seconds(other)
        elif name.startswith("checkpoint/") and name.endswith(".bpk"):
            continue  # burn's records: fresh parameter ids per process (module docstring)
        else:
            # run.json too: both were given the same data path, so it holds the same bytes.
            assert path.read_bytes() == other.read_bytes(), name


def test_generate_writes_the_command_lines_dataset(cli, data, workdir):
    # The session's dataset is dsdnet.generate("cutting", 40, seed=3, out=...).
    out = workdir / "parity-cutting-cli"
    run_cli(cli, "generate", "--task", "cutting", "--count", 40, "--seed", 3, "--out", out)
    assert_same_dataset(out, data.path)


def test_generate_with_options_writes_the_command_lines_dataset(cli, workdir):
    for task, view, previews in (("pickplace-fixed", "ours", 2), ("pickplace-random", None, 1)):
        cli_out, py_out = workdir / f"parity-{task}-cli", workdir / f"parity-{task}-py"
        args = ["generate", "--task", task, "--count", 6, "--seed", 2, "--previews", previews,
                "--out", cli_out]
        run_cli(cli, *args, *(["--view", view] if view else []))
        dsdnet.generate(task, 6, seed=2, out=py_out, previews=previews, view=view)
        assert_same_dataset(cli_out, py_out)
        assert len(list((py_out / "previews").glob("*.png"))) == previews


def test_train_writes_the_command_lines_run(cli, data, run, workdir):
    # The session's run is dsdnet.train(data, ..., epochs=2, batch_size=16).
    out = workdir / "parity-run-cli"
    run_cli(cli, "train", "--data", data.path, "--out", out, "--epochs", 2, "--batch-size", 16)
    assert_same_run(out, run.path)


def test_train_with_every_option_writes_the_command_lines_run(cli, data, workdir):
    options = dict(n_head="regress", epochs=3, patience=5, batch_size=8, lr=0.002,
                   lr_drop_after=1, lr_drop_factor=0.5, schedule="cosine", eps=1e-6,
                   micro_batches=1, augment="default", loss="sum", train_padded=True, seed=7)
    cli_out, py_out = workdir / "parity-options-cli", workdir / "parity-options-py"
    flags = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        flags += [flag] if value is True else [flag, value]
    run_cli(cli, "train", "--data", data.path, "--out", cli_out, "--model", "dsdnet",
            "--preset", "compact", *flags)
    dsdnet.train(data, py_out, "dsdnet", "compact", **options)
    stored = json.loads((py_out / "run.json").read_text())
    assert stored["model"]["count_head"] == "regress"
    assert stored["train"]["seed"] == 7 and stored["train"]["schedule"] == "cosine"
    assert stored["train"]["micro_batches"] == 1 and stored["train"]["loss"] == "sum"
    assert_same_run(cli_out, py_out)
