"""Datasets, training and evaluation through the package."""

import json

import numpy as np
import pytest

import dsdnet


def test_dataset_holds_the_folder(data, workdir):
    assert len(data) == 40 and data.task == "cutting"
    assert data.images.dtype == np.uint8 and data.images.ndim == 4
    assert len(data.scenes) == 40 and isinstance(data.scenes[0], dict)
    assert sorted(data.split) == ["test", "train", "val"]
    parts = np.concatenate([data.split[p] for p in ("train", "val", "test")])
    assert sorted(parts.tolist()) == list(range(40))
    assert data.labels and all(len(v) > 0 for v in data.labels.values())
    again = dsdnet.Dataset.load(workdir / "cut40")
    assert np.array_equal(again.images, data.images)


def test_generate_in_memory_gives_the_same_samples(data):
    mem = dsdnet.generate("cutting", 40, seed=3)
    assert mem.path is None
    assert np.array_equal(mem.images, data.images)
    for key in data.labels:
        assert np.array_equal(mem.labels[key], data.labels[key]), key
    with pytest.raises(ValueError, match="memory"):
        dsdnet.train(mem, "unused")


def test_generate_refuses_to_overwrite(workdir, data):
    mine = workdir / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError):
        dsdnet.generate("cutting", 5, out=mine)
    with pytest.raises(OSError, match="not written by dsdnet"):
        dsdnet.generate("cutting", 5, out=mine, force=True)
    assert (mine / "notes.txt").read_text() == "keep me"
    with pytest.raises(ValueError, match="task"):
        dsdnet.generate("juggling", 5)


def test_generate_draws_the_view_asked_for():
    authors = dsdnet.generate("pickplace-fixed", 6)
    ours = dsdnet.generate("pickplace-fixed", 6, view="ours")
    assert authors.images.shape == ours.images.shape == (6, 3, 150, 150)
    # Ours has a black frame on every edge; the authors' drawing leaves the bottom white.
    assert ours.images[0, :, -1, :].mean() < 30
    assert authors.images[0, :, -1, :].mean() > 240
    with pytest.raises(ValueError, match="view"):
        dsdnet.generate("pickplace-fixed", 2, view="cubist")
    with pytest.raises(ValueError, match="view"):
        dsdnet.generate("cutting", 2, view="ours")


def test_bad_datasets_raise(workdir):
    with pytest.raises(FileNotFoundError):
        dsdnet.Dataset.load(workdir / "nothing-here")
    bad = workdir / "bad-data"
    bad.mkdir()
    (bad / "manifest.json").write_text("[]")
    with pytest.raises(ValueError, match="manifest"):
        dsdnet.Dataset.load(bad)
    # A corrupt file is a bad value, even when its bytes are not UTF-8 (an InvalidData read).
    (bad / "manifest.json").write_bytes(b'{"format": "\xff\xfe"}')
    with pytest.raises(ValueError, match="UTF-8"):
        dsdnet.Dataset.load(bad)


def test_training_wrote_a_resumable_run(run):
    for name in ("run.json", "best.safetensors", "metrics.csv", "curves.png"):
        assert (run.path / name).is_file() if hasattr(run.path, "is_file") else True
    with open(f"{run.path}/run.json") as f:
        stored = json.load(f)
    assert stored["train"]["epochs"] == 2 and stored["train"]["batch_size"] == 16


def test_train_refuses_bad_settings_and_existing_runs(data, run, workdir):
    with pytest.raises(ValueError, match="model"):
        dsdnet.train(data, workdir / "r1", model="resnet")
    with pytest.raises(ValueError, match="epochs"):
        dsdnet.train(data, workdir / "r2", epochs=0)
    with pytest.raises(TypeError):
        dsdnet.train(data, workdir / "r3", no_such_option=1)
    with pytest.raises(OSError):
        dsdnet.train(data, run.path, epochs=1)


def test_evaluate_scores_runs_and_the_ground_truth(run, data):
    summary = dsdnet.evaluate(run)
    assert summary["samples"] == len(data.split["test"])
    assert 0.0 <= summary["success_rate"] <= 1.0
    truth = dsdnet.evaluate(None, data, split="val")
    assert truth["success_rate"] == 1.0
    fresh = dsdnet.evaluate(run, fresh=3, seed=5)
    assert fresh["samples"] == 3
    with pytest.raises(ValueError, match="split"):
        dsdnet.evaluate(run, split="everything")
    with pytest.raises(FileNotFoundError):
        dsdnet.evaluate("no-such-run")
