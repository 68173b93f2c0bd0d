"""Bad input through the binding, fuzzed as the command line's loaders are
(crates/dsdnet/tests/fuzz/, docs/reliability.md): a dataset's files and a run's files
mutated the same ways (flipped, overwritten, cut, duplicated bytes, numbers replaced by
extremes, random bytes) and loaded through dsdnet.Dataset.load and dsdnet.Run; images of
every dtype, shape and value (NaN, infinities, sizes past the memory limit) to Run.predict;
paths, numbers and settings to dsdnet.dmp; mutated option strings and extreme numbers to
generate, train, evaluate, executors, and the sim helpers' scene and judge.

Every case must answer within 5 seconds with a Python exception of an expected kind
(ValueError, OSError, TypeError, OverflowError) and a message, or with a result; the
cases known to be bad must raise. A Rust panic (pyo3's PanicException), any other
exception, a crash or a hang fails. The cases run in a child Python (this file run as a
script), so a segfault or an abort fails the test instead of killing pytest. Seeded: a
failing case is found again by its seed and index.
"""

import json
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

SEED = 41
# The child's memory limit: any request past it is refused before it allocates, so no case
# can spend seconds on a huge but allowed allocation.
MEMORY_LIMIT = "256M"
ALLOWED = (ValueError, OSError, TypeError, OverflowError)

TOKENS = ["0", "-1", "1e308", "-1e308", "1e-320", "NaN", "inf", "18446744073709551615",
          "4294967296", "1000000000", "-0", '""', "null", "[]", "{}", "true", ",", "\n",
          '"', "e", "."]
NUMBERS = [0, 1, -1, 2, 3, 2**31, 2**32, 2**63 - 1, 2**63, 2**64 - 1, 2**64, 10**15, -(2**63)]
FLOATS = [0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e-320, 1e300, 1e308, float("inf"),
          float("-inf"), float("nan"), 7.0, 0.015]


def mutate(valid, rng, hot):
    """One mutated (or, one case in ten, random) input from `valid` (bytes), as the Rust
    fuzzer's `mutate`."""
    if rng.randrange(10) == 0:
        return rng.randbytes(rng.randrange(2 * min(len(valid), 4096) + 1))
    b = bytearray(valid)
    for _ in range(1 + rng.randrange(4)):
        if not b:
            b.append(rng.randrange(256))
            continue
        n = len(b)
        h = min(hot, n)
        at = [rng.randrange(h), n - 1 - rng.randrange(h), rng.randrange(n), rng.randrange(n)][rng.randrange(4)]
        kind = rng.randrange(7)
        if kind == 0:
            b[at] ^= 1 << rng.randrange(8)
        elif kind == 1:
            b[at] = rng.randrange(256)
        elif kind == 2:
            del b[at:]
        elif kind == 3:
            del b[at:min(at + 1 + rng.randrange(64), n)]
        elif kind == 4:
            copy = b[at:min(at + 1 + rng.randrange(64), n)]
            to = rng.randrange(len(b))
            b[to:to] = copy
        elif kind == 5:
            s = e = at
            word = lambda c: chr(c).isalnum() or chr(c) in ".-+"  # noqa: E731
            while s > 0 and word(b[s - 1]):
                s -= 1
            while e < n and word(b[e]):
                e += 1
            b[s:e] = rng.choice(TOKENS).encode()
        else:
            b[at:at] = rng.choice(TOKENS).encode()
    return bytes(b)


def mutated_text(valid, rng):
    return mutate(valid.encode(), rng, 8).decode("utf-8", errors="replace")


class Tally:
    """Each case's answer: refused (an expected exception), accepted, or unexpected."""

    def __init__(self):
        self.counts = {}
        self.unexpected = []

    def case(self, target, index, work, must_refuse=False):
        row = self.counts.setdefault(target, {"refused": 0, "accepted": 0, "seconds": 0.0,
                                               "messages": []})
        start = time.perf_counter()
        try:
            work()
        except ALLOWED as e:
            row["refused"] += 1
            if len(row["messages"]) < 4:
                row["messages"].append(f"{type(e).__name__}: {e}"[:200])
            if not str(e):
                self.unexpected.append((target, index, f"{type(e).__name__} without a message"))
        except BaseException as e:  # noqa: B036 (a PanicException is a BaseException)
            self.unexpected.append((target, index, f"{type(e).__module__}.{type(e).__name__}: {e}"[:400]))
        else:
            row["accepted"] += 1
            if must_refuse:
                self.unexpected.append((target, index, "accepted a bad input"))
        took = time.perf_counter() - start
        row["seconds"] += took
        if took > 5.0:
            self.unexpected.append((target, index, f"took {took:.1f} s"))


def fixtures(root, dsdnet):
    """A 4-sample cutting dataset and a 1-epoch run on it (as crates/dsdnet/tests/fuzz_loaders.rs)."""
    data = dsdnet.generate("cutting", 4, seed=7, out=root / "data", previews=0)
    run = dsdnet.train(data, root / "run", epochs=1)
    return data, run


def fuzz_files(tally, rng, root, source, names, load, cases):
    for name, hot in names:
        copy = root / f"fuzz-{source.name}-{name}"
        shutil.copytree(source, copy)
        valid = (copy / name).read_bytes()
        for i in range(cases):
            (copy / name).write_bytes(mutate(valid, rng, hot))
            tally.case(f"{source.name}/{name}", i, lambda: load(copy))


def fuzz_images(tally, rng, run, np):
    c, h, w = run.image_shape
    dtypes = ["uint8", "uint8", "float32", "float64", "int8", "int32", "int64", "float16",
              "bool", "complex64", ">f8", "object", "U3"]
    dims = [0, 1, 2, 3, c, h, w, h - 1, w + 1, 150, 2**40]
    bad_values = [float("nan"), float("inf"), -float("inf"), -0.5, 1.5, 255.0, 1e308]
    for i in range(200):
        dtype = rng.choice(dtypes)
        if rng.randrange(3):
            shape = [rng.choice([1, 2, 3]), c, h, w][4 - rng.choice([2, 3, 4]):]
            for _ in range(rng.randrange(3)):
                shape[rng.randrange(len(shape))] = rng.choice(dims)
        else:
            shape = [rng.choice(dims) for _ in range(rng.randrange(6))]
        shape = tuple(shape)
        try:
            if np.prod([float(d) for d in shape]) > 1e6:
                images = np.broadcast_to(np.zeros((), dtype=dtype), shape)  # no memory
            else:
                images = np.random.default_rng(i).random(shape).astype(dtype)
                if images.size and dtype.startswith("float") and rng.randrange(2):
                    images.flat[rng.randrange(images.size)] = rng.choice(bad_values)
        except (ValueError, TypeError, MemoryError):
            continue  # numpy refused to make it
        tally.case("Run.predict", i, lambda: run.predict(images))
    others = [None, "images", b"\x00" * 10, [1, 2, 3], [[0.5] * w] * (h - 1) + [[0.5]],
              {"a": 1}, 3.5, (x for x in range(3)), np.zeros((1, c, h, w), dtype=object)]
    for i, obj in enumerate(others):
        tally.case("Run.predict (not an array)", i, lambda: run.predict(obj), must_refuse=True)
    known_bad = [
        np.zeros((c, h, w), dtype=np.int32),
        np.full((c, h, w), np.nan, dtype=np.float32),
        np.full((c, h, w), np.inf),
        np.full((c, h, w), -0.5),
        np.full((c, h, w), 1.5),
        np.zeros((1, 1, c, h, w), dtype=np.uint8),
        np.zeros((0, c, h, w), dtype=np.uint8),
        np.zeros((c, h + 1, w), dtype=np.uint8),
        np.broadcast_to(np.zeros((), dtype=np.uint8), (2**20, c, h, w * 1000)),
        np.broadcast_to(np.zeros((), dtype=np.float64), (2**40, c, h, w)),
    ]
    for i, images in enumerate(known_bad):
        tally.case("Run.predict (bad)", i, lambda: run.predict(images), must_refuse=True)


def fuzz_dmp(tally, rng, dsdnet, np):
    dmp = dsdnet.dmp
    path = np.stack([np.linspace(0, 1, 30), np.cos(np.linspace(0, 3, 30))], axis=1)
    for i in range(200):
        p = path.copy()
        if rng.randrange(2):
            p.flat[rng.randrange(p.size)] = rng.choice(FLOATS)
        if rng.randrange(4) == 0:
            p = p[: rng.randrange(4)]
        if rng.randrange(6) == 0:
            p = rng.choice([p.ravel(), p[None], "path", None, [[1, 2], [3]]])
        n_bfs = rng.choice([20, 20, 0, 1, 10**9, 2**40, -1])
        ay, dt = rng.choice([7.0] * 4 + FLOATS), rng.choice([0.015] * 4 + FLOATS)
        form = rng.choice(["pydmps", "robust", mutated_text("pydmps", rng)])
        by = rng.choice([None, None] + FLOATS)
        tally.case("dmp.fit", i, lambda: dmp.fit(p, n_bfs, ay, dt, form, by).rollout(
            tau=rng.choice([None, 1.0] + FLOATS)))
        b, d, n = rng.choice([0, 1, 2, 3]), rng.choice([0, 1, 2]), rng.choice([0, 1, 5, 5])
        y0 = np.zeros((b, d))
        goal = np.ones((rng.choice([b, b, b + 1]), d))
        w = np.zeros((b, d, rng.choice([n, n, n + 1])))
        tau = np.full(rng.choice([b, b, 0]), rng.choice([1.0, 1.0] + FLOATS))
        if w.size and rng.randrange(2):
            w.flat[rng.randrange(w.size)] = rng.choice(FLOATS)
        ay, dt = rng.choice([7.0] + FLOATS), rng.choice([0.015] * 4 + FLOATS)
        tally.case("dmp.rollout_batch", i, lambda: dmp.rollout_batch(y0, goal, w, tau, n, ay, dt))
    d = dmp.fit(path, 10, 7.0, 0.015)
    known_bad = [
        lambda: dmp.fit(path, 0, 7.0, 0.015),
        lambda: dmp.fit(path, 20, 7.0, 0.0),
        lambda: dmp.fit(path, 20, 7.0, float("nan")),
        lambda: dmp.fit(path, 20, -1.0, 0.015),
        lambda: dmp.fit(path, 20, 7.0, 1e-300),
        lambda: dmp.fit(path, 10**9, 7.0, 0.015),
        lambda: dmp.fit(path[:, 0], 20, 7.0, 0.015),
        lambda: dmp.fit(path[:0], 20, 7.0, 0.015),
        lambda: dmp.fit(np.full_like(path, np.nan), 20, 7.0, 0.015),
        lambda: dmp.fit(path, 20, 7.0, 0.015, formulation="fast"),
        lambda: d.rollout(tau=0.0),
        lambda: d.rollout(tau=1e-300),
        lambda: d.rollout(y0=[0.0]),
        lambda: dmp.Dmp([0.0], [1.0], np.zeros((2, 5)), ay=7.0, dt=0.015),
        lambda: dmp.Executor([]),
        lambda: dmp.Executor([d], joining="jump"),
        lambda: dmp.Executor([d], joining="smooth", switch_at=2.0),
        lambda: dmp.Executor([d], joining="smooth", switch_at="arrive"),
        lambda: dmp.Executor([d], joining="smooth", switch_at=float("nan")),
    ]
    for i, work in enumerate(known_bad):
        tally.case("dmp (bad)", i, work, must_refuse=True)


def fuzz_options(tally, rng, dsdnet, np, root, data, run):
    """Mutated option strings and extreme numbers, through every entry point that takes them."""
    train_names = {"model": "dsdnet", "preset": "compact", "n_head": "classify",
                   "schedule": "plateau", "augment": "default", "loss": "sum", "device": "cpu"}
    train_numbers = {"epochs": NUMBERS, "patience": NUMBERS, "batch_size": NUMBERS,
                     "lr": FLOATS, "lr_drop_after": NUMBERS, "lr_drop_factor": FLOATS,
                     "eps": FLOATS, "micro_batches": NUMBERS}
    for i in range(30):
        options = {"epochs": 1}
        key = rng.choice(sorted(train_names))
        options[key] = rng.choice([train_names[key], mutated_text(train_names[key], rng)])
        if options.get("preset") == "paper":
            options["preset"] = "compact"
        key = rng.choice(sorted(train_numbers))
        options[key] = rng.choice(train_numbers[key])
        if key == "epochs" and options[key] > 1:
            options[key] = 1  # a valid long training is no fuzz case
        out = root / f"train-{i}"
        tally.case("train", i, lambda: dsdnet.train(data, out, **options))
    for i in range(40):
        task = rng.choice(["cutting", "pickplace-fixed", mutated_text("pickplace-random", rng)])
        count = rng.choice([0, 1, 2, -1, 2**64, 10**15, 10**18])
        view = rng.choice([None, "ours", mutated_text("authors-style", rng)])
        previews = rng.choice([0, 1, -1, 10**9, 2**64])
        seed = rng.choice(NUMBERS)
        out = root / f"generate-{i}"
        tally.case("generate", i, lambda: dsdnet.generate(task, count, seed, out, previews=previews,
                                                          view=view))
    for i in range(60):
        options = {}
        for key, valid in (("split", "test"), ("view", "ours"), ("joining", "smooth"), ("device", "cpu")):
            if rng.randrange(3) == 0:
                options[key] = mutated_text(valid, rng)
        for key in ("rate", "arrive_within"):
            if rng.randrange(3) == 0:
                options[key] = rng.choice(FLOATS)
        if rng.randrange(3) == 0:
            options["switch_at"] = rng.choice(FLOATS + ["arrive", mutated_text("arrive", rng)])
        if rng.randrange(4) == 0:
            options["fresh"] = rng.choice([0, 1, -1, 10**15, 2**64])
        split = options.pop("split", "test")
        fresh = options.pop("fresh", None)
        tally.case("evaluate", i, lambda: dsdnet.evaluate(run, split=split, fresh=fresh, **options))
    (motion,) = run.predict(data.images[0])
    for i in range(100):
        joining = rng.choice(["stop", "smooth", mutated_text("smooth", rng)])
        switch_at = rng.choice([None] * 8 + ["arrive", mutated_text("arrive", rng)] + FLOATS)
        gain = rng.choice([None] * 8 + FLOATS)
        within = rng.choice([None] * 8 + FLOATS)
        steps = [0.015] * 20
        if rng.randrange(2):
            steps[rng.randrange(20)] = rng.choice(FLOATS)
        measured = rng.choice([None] * 4 + [np.zeros(2), np.full(2, np.nan), np.zeros(3)])

        def execute():
            ex = motion.executor(joining, switch_at, gain, within)
            for dt in steps:
                ex.step(dt, measured)
        tally.case("Motion.executor", i, execute)
    known_bad = [
        lambda: dsdnet.train(data, root / "b0", model="resnet"),
        lambda: dsdnet.train(data, root / "b1", preset="huge"),
        lambda: dsdnet.train(data, root / "b2", n_head="guess"),
        lambda: dsdnet.train(data, root / "b3", schedule="linear"),
        lambda: dsdnet.train(data, root / "b4", augment="wild"),
        lambda: dsdnet.train(data, root / "b5", loss="l3"),
        lambda: dsdnet.train(data, root / "b6", device="gpu"),
        lambda: dsdnet.train(data, root / "b7", epochs=0),
        lambda: dsdnet.train(data, root / "b8", epochs=-1),
        lambda: dsdnet.train(data, root / "b9", batch_size=0),
        lambda: dsdnet.train(data, root / "b10", epochs=1, lr=float("nan")),
        lambda: dsdnet.train(data, root / "b11", epochs=1, lr=-1.0),
        lambda: dsdnet.train(data, root / "b12", epochs=1, lr=float("inf")),
        lambda: dsdnet.train(data, root / "b13", epochs=1, eps=float("nan")),
        lambda: dsdnet.train(data, root / "b14", epochs=1, micro_batches=0),
        lambda: dsdnet.train(data, root / "b15", epochs=1, lr_drop_factor=float("nan")),
        lambda: dsdnet.train(root / "no-such-data", root / "b16"),
        lambda: dsdnet.train(data, run.path, epochs=1),
        lambda: dsdnet.generate("juggling", 2),
        lambda: dsdnet.generate("cutting", -1),
        lambda: dsdnet.generate("cutting", 10**15),
        lambda: dsdnet.generate("cutting", 2, view="ours"),
        lambda: dsdnet.generate("pickplace-fixed", 2, view="cubist"),
        lambda: dsdnet.generate("cutting", 2, seed=-1),
        lambda: dsdnet.evaluate(run, split="everything"),
        lambda: dsdnet.evaluate(run, view="cubist"),
        lambda: dsdnet.evaluate(run, joining="jump"),
        lambda: dsdnet.evaluate(run, joining="smooth", switch_at=0.0),
        lambda: dsdnet.evaluate(run, joining="smooth", switch_at=float("nan")),
        lambda: dsdnet.evaluate(run, joining="smooth", switch_at="later"),
        lambda: dsdnet.evaluate(run, joining="smooth", rate=float("nan")),
        lambda: dsdnet.evaluate(run, joining="smooth", rate=0.0),
        lambda: dsdnet.evaluate(run, fresh=10**15),
        lambda: dsdnet.evaluate(run, device="gpu"),
        lambda: dsdnet.evaluate(None),
        lambda: dsdnet.Run(run.path, device="gpu"),
        lambda: motion.executor("jump"),
        lambda: motion.executor("smooth", switch_at=1.5),
        lambda: motion.executor("smooth", switch_at="arrive", arrive_within=-1.0),
    ]
    for i, work in enumerate(known_bad):
        tally.case("options (bad)", i, work, must_refuse=True)


def fuzz_scenes(tally, rng, dsdnet, np):
    native = dsdnet._native
    for i in range(30):
        task = rng.choice(["cutting", "pickplace-random", mutated_text("pickplace-fixed", rng)])
        tally.case("sim.scene", i, lambda: native.scene(task, rng.choice(NUMBERS), rng.choice(NUMBERS)))
    scene = native.scene("cutting", 3, 1)
    motion = np.stack([np.linspace(0, 1, 50), np.linspace(0, 1, 50)], axis=1)
    for i in range(150):
        text = mutate(scene.encode(), rng, 64).decode("utf-8", errors="replace")
        positions = motion
        if rng.randrange(4) == 0:
            positions = rng.choice([motion[:0], motion[:, :1], np.full((3, 2), np.nan),
                                    np.zeros((0, 0)), np.full((2, 2), 1e308)])
        tally.case("sim.judge", i, lambda: native.judge(text, positions))


def child(root, seed):
    os.environ["DSDNET_MEMORY_LIMIT"] = MEMORY_LIMIT
    import numpy as np

    import dsdnet

    rng = random.Random(seed)
    tally = Tally()
    data, run = fixtures(root, dsdnet)
    start = time.perf_counter()
    fuzz_files(tally, rng, root, data.path, [("manifest.json", 512), ("scenes.json", 512),
                                              ("data.npz", 4096)], dsdnet.Dataset.load, 100)

    def load_run(folder):
        r = dsdnet.Run(folder)
        r.predict(data.images[0])

    fuzz_files(tally, rng, root, Path(run.path), [("run.json", 512), ("best.safetensors", 4096)],
               load_run, 100)
    fuzz_images(tally, rng, run, np)
    fuzz_dmp(tally, rng, dsdnet, np)
    fuzz_options(tally, rng, dsdnet, np, root, data, run)
    fuzz_scenes(tally, rng, dsdnet, np)
    print(json.dumps({"counts": tally.counts, "unexpected": tally.unexpected,
                      "seconds": time.perf_counter() - start}))


def test_bad_input_through_the_binding_raises_and_never_crashes(tmp_path):
    # A hang fails by the timeout: the cases take about 5 seconds.
    r = subprocess.run([sys.executable, __file__, str(tmp_path), str(SEED)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"the fuzzing Python ended with {r.returncode}: {r.stderr[-3000:]}"
    result = json.loads(r.stdout.strip().splitlines()[-1])
    counts = result["counts"]
    print(json.dumps(result, indent=1))
    assert result["unexpected"] == [], result["unexpected"]
    # The file loaders refuse most mutated files, as the command line's fuzzers demand.
    for name in ("data/manifest.json", "data/scenes.json", "data/data.npz", "run/run.json",
                 "run/best.safetensors"):
        assert counts[name]["refused"] > counts[name]["accepted"], (name, counts[name])
    assert counts["Run.predict"]["refused"] > 100
    assert sum(c["refused"] for c in counts.values()) > 1000


if __name__ == "__main__":
    child(Path(sys.argv[1]), int(sys.argv[2]))
