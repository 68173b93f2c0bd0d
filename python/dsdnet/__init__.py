"""dsdnet from Python: Deep Segmented DMP Networks (Anarossi et al., CASE 2023).

Everything runs in the Rust library underneath (the same code as the ``dsdnet`` command
line); numpy arrays go in and come out. The GIL is released while DMPs roll out, networks run
and models train, so other Python threads keep going.

    import dsdnet
    data = dsdnet.generate("cutting", 40, out="data/cut40")
    run = dsdnet.train(data, "runs/cut40", epochs=2)
    motion = run.predict(data.images[data.split["test"][0]])[0]
    motion.positions            # (T, D) array

Errors are ``FileNotFoundError`` (a missing file or folder), ``FileExistsError`` (an output
that exists), ``OSError`` (other input/output), ``ValueError`` (a bad value, shape, dtype or
setting) with the command line's one-line message. See docs/python.md.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _native, dmp
from ._native import Motion, Run
from .client import Answer, Client, ServeError

__version__: str = _native.__version__

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["Answer", "Client", "Dataset", "Motion", "Run", "ServeError", "dmp", "evaluate",
           "generate", "train"]


class Dataset:
    """A task dataset (the folder ``dsdnet generate`` writes), in memory.

    ``images``: uint8 array ``(N, C, H, W)``; ``labels``: dict of every label array of
    ``data.npz`` (segment DMPs, CIMEDNet labels, dense ground-truth motion); ``scenes``: list
    of each sample's world as dicts; ``split``: ``{"train", "val", "test"}`` index arrays;
    ``manifest``: ``manifest.json`` as a dict; ``path``: the folder (None if the dataset was
    generated in memory only).
    """

    def __init__(
        self,
        images: np.ndarray,
        labels: Dict[str, np.ndarray],
        scenes: List[Dict[str, Any]],
        split: Dict[str, np.ndarray],
        manifest: Dict[str, Any],
        path: Optional[Path],
    ) -> None:
        self.images = images
        self.labels = labels
        self.scenes = scenes
        self.split = split
        self.manifest = manifest
        self.path = path

    @classmethod
    def load(cls, dir: PathLike) -> "Dataset":
        """Reads the dataset folder ``dir``, checked as the command line checks it (every
        array against the manifest, all values finite, the split consistent)."""
        root = Path(dir)
        manifest = json.loads(_native.check_dataset(os.fspath(root)))
        with np.load(root / manifest["files"]["data"]) as npz:
            arrays = {key: npz[key] for key in npz.files}
        with open(root / manifest["files"]["scenes"], encoding="utf-8") as f:
            scenes = json.load(f)
        split = {
            part: np.asarray(manifest["split"][part], dtype=np.int64)
            for part in ("train", "val", "test")
        }
        images = arrays.pop("images")
        return cls(images, arrays, scenes, split, manifest, root)

    @property
    def task(self) -> str:
        """``cutting``, ``pickplace-fixed``, ``pickplace-random`` or ``recorded``."""
        return self.manifest["task"]

    def __len__(self) -> int:
        return int(self.images.shape[0])

    def __repr__(self) -> str:
        where = f", path='{self.path}'" if self.path is not None else ""
        return f"Dataset(task='{self.task}', count={len(self)}{where})"


def generate(
    task: str,
    count: Optional[int] = None,
    seed: int = 1,
    out: Optional[PathLike] = None,
    *,
    force: bool = False,
    previews: int = 6,
    view: Optional[str] = None,
) -> Dataset:
    """Makes a task dataset (``cutting``, ``pickplace-fixed``, ``pickplace-random``) of
    ``count`` samples (default: the paper's size) from ``seed``, as ``dsdnet generate``.
    ``view`` draws pick-and-place scenes ``"authors-style"`` (the default) or ``"ours"``.

    With ``out`` the dataset is written there (the folder must be new or empty; ``force``
    replaces an earlier dataset, never another folder) and can be trained on; without it the
    dataset lives in memory only. Ctrl-C stops it with nothing written.
    """
    if out is None:
        with tempfile.TemporaryDirectory(prefix="dsdnet-") as tmp:
            where = Path(tmp) / "data"
            _native.generate(task, os.fspath(where), count, seed, False, 0, view)
            data = Dataset.load(where)
        data.path = None
        return data
    _native.generate(task, os.fspath(out), count, seed, force, previews, view)
    return Dataset.load(out)


def _folder(value: Union[PathLike, Dataset, Run, None], what: str) -> Optional[str]:
    if value is None:
        return None
    if isinstance(value, Dataset):
        if value.path is None:
            raise ValueError(
                f"{what}: this dataset lives in memory only; generate it with out=FOLDER"
            )
        return os.fspath(value.path)
    if isinstance(value, Run):
        return os.fspath(value.path)
    return os.fspath(value)


def train(
    data: Union[PathLike, Dataset],
    out: PathLike,
    model: Optional[str] = None,
    preset: Optional[str] = None,
    **options: Any,
) -> Run:
    """Trains ``model`` (``dsdnet``, the default, ``cimednet-eq``, ``cimednet-plus``) with
    ``preset`` (``compact``, the default, or ``paper``) on the dataset ``data`` (a folder, or a
    Dataset written to one) into the run folder ``out``, as ``dsdnet train``, and returns the
    run.

    ``options`` are the command line's, with the same defaults: ``n_head``, ``epochs``,
    ``patience``, ``batch_size``, ``lr``, ``lr_drop_after``, ``lr_drop_factor``, ``schedule``,
    ``eps``, ``micro_batches``, ``augment``, ``loss``, ``train_padded``, ``device``, ``seed``,
    ``resume``, ``force``. One line per epoch goes to stderr. Ctrl-C stops after the epoch in
    progress (resumable with ``resume=True``) and raises ``KeyboardInterrupt``. With
    ``resume=True`` the run keeps its stored settings: ``epochs`` extends it (``run.json``
    records the change), and any other option that differs from the stored one raises
    ``ValueError`` naming it.
    """
    folder = _folder(data, "data")
    _native.train(folder, os.fspath(out), model, preset, **options)
    return Run(os.fspath(out))


def evaluate(
    run: Union[PathLike, Run, None],
    data: Union[PathLike, Dataset, None] = None,
    split: str = "test",
    fresh: Optional[int] = None,
    seed: Optional[int] = None,
    **options: Any,
) -> Dict[str, Any]:
    """Scores a run (``run=None``: the ground truth of ``data``) on a split (``train``,
    ``val``, ``test``) of ``data`` (default: the dataset it was trained on), or on ``fresh``
    newly generated scenes from ``seed`` (default 1000), as ``dsdnet evaluate``. Returns the
    summary of EVAL.json as a dict (RMSE, DTW, success rate, segment-count accuracy).

    ``options``: ``view``, ``joining``, ``switch_at`` (a share or ``"arrive"``), ``arrive_within``,
    ``via_within``,
    ``rate`` (as the command line's flags)
    and ``out`` (write the whole evaluation file there).
    """
    if "out" in options and options["out"] is not None:
        options["out"] = os.fspath(options["out"])
    summary = _native.evaluate(
        _folder(run, "run"), _folder(data, "data"), split, fresh, seed, **options
    )
    return json.loads(summary)
