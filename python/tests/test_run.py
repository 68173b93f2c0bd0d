"""dsdnet.Run: prediction equal to the command line's, batches, threads, bad input."""

import csv
import os
import struct
import subprocess
import sys
import threading
import time
import warnings
import zlib

import numpy as np
import pytest

import dsdnet
from conftest import REPO


def write_png(path, image):
    """A (C, H, W) uint8 image (C = 1 or 3) as a PNG, without any imaging library."""
    c, h, w = image.shape
    pixels = image[0] if c == 1 else np.ascontiguousarray(np.transpose(image, (1, 2, 0)))
    raw = b"".join(b"\x00" + pixels[r].tobytes() for r in range(h))

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", w, h, 8, 0 if c == 1 else 2, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_run_describes_itself(run, data):
    assert run.model == "dsdnet" and run.task == "cutting"
    assert run.image_shape == data.images.shape[1:]
    assert run.segments >= 2 and run.parameters > 0 and len(run.dof_names) == 2


def test_predict_equals_the_command_line_on_the_same_png(run, data, workdir, cli):
    binary = cli
    i = int(data.split["test"][0])
    image = data.images[i]
    png, out = workdir / "test.png", workdir / "test.csv"
    write_png(png, image)
    subprocess.run([binary, "predict", "--run", str(run.path), "--image", str(png), "--out", str(out)],
                   check=True, capture_output=True)
    with open(out) as f:
        rows = list(csv.reader(f))[1:]
    cli = np.array([[float(v) for v in r[2:]] for r in rows])
    cli_segments = np.array([int(r[0]) for r in rows])
    (motion,) = run.predict(image)
    assert motion.positions.shape == cli.shape
    assert np.array_equal(motion.positions, cli)
    for k, (start, end) in enumerate(motion.segments):
        assert (cli_segments[start:end] == k).all()
    # A float image in [0, 1] is the same image.
    (again,) = run.predict(image.astype(np.float64) / 255.0)
    assert np.array_equal(again.positions, motion.positions)


def test_motion_holds_its_segments(run, data):
    (m,) = run.predict(data.images[0])
    s, d = run.segments, len(run.dof_names)
    assert 1 <= m.count <= s
    assert m.y0.shape == (s, d) and m.goal.shape == (s, d) and m.tau.shape == (s,)
    assert m.w.ndim == 3 and m.w.shape[:2] == (s, d)
    assert len(m.segments) == m.count and m.segments[-1][1] == m.positions.shape[0]
    assert len(m.dmps()) == m.count
    ex = m.executor("stop")
    while not ex.finished:
        ex.step(m.dt)
    assert ex.count == m.count


def batch_of_64(data):
    return data.images[np.arange(64) % len(data)]


def best_of(repeats, work):
    """The shortest of `repeats` timings of `work()` (as timeit), and its last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = work()
        best = min(best, time.perf_counter() - start)
    return best, result


def cpu_ticks():
    """(steal, total) ticks of all CPUs from /proc/stat's `cpu` line, or None (as
    scripts/bench_pytorch.py and `training::bench::CpuSteal`)."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in next(l for l in f if l.startswith("cpu ")).split()[1:9]]
    except (OSError, StopIteration, ValueError):
        return None
    return (fields[7], sum(fields)) if len(fields) == 8 else None


def steal_since(start):
    """The share (percent) of CPU time the hypervisor gave to other guests since `start`."""
    end = cpu_ticks()
    if start is None or end is None or end[1] <= start[1]:
        return 0.0
    return 100.0 * max(end[0] - start[0], 0) / (end[1] - start[1])


# Above this share of stolen CPU time an attempt's timings say nothing about the code: on a
# shared 2-core VM at 30-40 % steal a batch of 64 took 30-40 ms instead of 6.5.
QUIET_STEAL_PERCENT = 10.0


# A quiet attempt must reach this ratio. The 3x holds here (3.3-3.8x, docs/python.md)
# but depends on the machine, not only on the code: on a CI machine whose single calls were
# 1.6x faster than here (0.49 against 0.80 ms) and whose second core added less, a batch of 64
# gave 2.5-2.6x in eight quiet attempts. 2x still fails on the regressions this test exists
# for: a batch that faults its memory in again on every call (below 1x), and mostly one pass
# split between the threads in pieces too small to pay (1.5-2.1x; docs/python.md).
QUIET_RATIO = 2.0


def test_a_batch_is_faster_per_image_than_single_calls(run, data):
    # Each attempt takes the best of several timings of both (as timeit), and the test passes
    # on the first quiet attempt that reaches 3x, or on the best quiet attempt of eight
    # reaching QUIET_RATIO. An attempt during which the hypervisor gave more than
    # QUIET_STEAL_PERCENT of the CPU to other guests does not count; if no attempt was quiet,
    # the batch must still be 1.5x faster.
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("a batch's speed-up needs the second core")
    images = batch_of_64(data)
    run.predict(images)  # warm up: the first batch maps the memory the later ones reuse
    attempts = []
    for _ in range(8):
        ticks = cpu_ticks()
        t_batch, batch = best_of(7, lambda: run.predict(images))
        t_single, singles = best_of(3, lambda: [run.predict(img)[0] for img in images])
        ratio, steal = t_single / t_batch, steal_since(ticks)
        attempts.append((ratio, steal))
        print(f"64 images: batch {t_batch * 1e3:.1f} ms, 64 single calls {t_single * 1e3:.1f} ms: "
              f"{ratio:.2f}x at {steal:.0f} % steal")
        if ratio >= 3.0 and steal <= QUIET_STEAL_PERCENT:
            break
    quiet = [r for r, s in attempts if s <= QUIET_STEAL_PERCENT]
    if quiet:
        assert max(quiet) >= QUIET_RATIO, attempts
        if max(quiet) < 3.0:
            warnings.warn(f"batch against single calls: {max(quiet):.2f}x at best, below the "
                          f"3x measured in docs/python.md (attempts: {attempts})")
    else:
        assert max(r for r, _ in attempts) >= 1.5, attempts
        warnings.warn(f"batch against single calls: no attempt below {QUIET_STEAL_PERCENT} % "
                      f"CPU steal, so the speed-up was not judged (attempts: {attempts})")
    for a, b in zip(batch, singles):
        assert a.count == b.count
        np.testing.assert_allclose(a.positions, b.positions, rtol=1e-4, atol=1e-4)


def test_the_batch_timing_example_runs(run, data):
    # examples/python/batch_timing.py, the loop behind docs/python.md's before/after table.
    script = REPO / "examples" / "python" / "batch_timing.py"
    out = subprocess.run([sys.executable, str(script), str(run.path), str(data.path), "--size", "8",
                          "--rounds", "1"], check=True, capture_output=True, text=True).stdout
    assert "cutting, 8 images (1, 100, 100)" in out
    assert "round 1: batch " in out and " steal " in out


def test_strided_arrays_predict_as_contiguous_ones(run, data):
    # A C-contiguous array is read as one slice, any other layout element by element.
    images = batch_of_64(data)[:6]
    flipped = images[::-1]
    assert not flipped.flags.c_contiguous
    for a, b in zip(run.predict(flipped), run.predict(np.ascontiguousarray(flipped))):
        assert np.array_equal(a.positions, b.positions)
    floats = images.astype(np.float32) / 255.0
    fortran = np.asfortranarray(floats)
    assert not fortran.flags.c_contiguous
    for a, b in zip(run.predict(fortran), run.predict(floats)):
        assert np.array_equal(a.positions, b.positions)
    bad = fortran.copy(order="F")
    bad[2, 0, 5, 7] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        run.predict(bad)


def test_two_threads_predict_at_once_and_agree(run, data):
    images = batch_of_64(data)
    alone = [m.positions for m in run.predict(images)]
    results = {}

    def work(k):
        results[k] = [m.positions for m in run.predict(images)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
        assert not t.is_alive()
    assert sorted(results) == [0, 1]
    for k in results:
        assert all(np.array_equal(a, b) for a, b in zip(results[k], alone))


def test_a_python_thread_runs_while_predict_works(run, data):
    # Run.predict releases the GIL (python/src/run.rs, py.detach) around the network: a
    # counting thread makes progress in the middle of a long batch. Holding the GIL, the
    # counter could only run at the call's edges, for about one switch interval (set to 1 ms
    # here) each side before the call starts and after it returns: never in the middle half
    # of a batch of 100 ms and more. (With the GIL held it got 10-15 ms at the end at the
    # default 5 ms interval on a loaded 2-core machine, and nothing in the middle.)
    images = data.images[np.arange(384) % len(data)]
    run.predict(images)  # warm up
    marks, stop = [], threading.Event()

    def count():
        n = 0
        while not stop.is_set():
            n += 1
            if n % 1000 == 0:
                marks.append(time.perf_counter())

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.001)
    counter = threading.Thread(target=count, daemon=True)
    counter.start()
    attempts = []
    try:
        while not marks:
            time.sleep(0.001)
        for _ in range(6):
            start = time.perf_counter()
            motions = run.predict(images)
            end = time.perf_counter()
            assert len(motions) == len(images)
            span = end - start
            if span < 0.1 and len(images) < 8192:
                images = np.concatenate([images, images])  # a faster machine: a longer batch
                continue
            inside = sum(start + span / 4 < m < end - span / 4 for m in marks[-200000:])
            attempts.append((round(span * 1e3, 1), inside))
            if inside >= 10:
                break
    finally:
        stop.set()
        counter.join(timeout=10)
        sys.setswitchinterval(interval)
    # At least 10 000 increments (10 marks) in the middle half of one batch.
    assert any(inside >= 10 for _, inside in attempts), f"(ms, marks inside): {attempts}"


def test_bad_images_raise_value_error(run, data):
    image = data.images[0]
    with pytest.raises(ValueError, match="dtype"):
        run.predict(image.astype(np.int32))
    with pytest.raises(ValueError, match="shape"):
        run.predict(image[None, None])
    with pytest.raises(ValueError, match="the model takes"):
        run.predict(image[:, :-1, :])
    nan = image.astype(np.float32) / 255.0
    nan[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        run.predict(nan)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        run.predict(image.astype(np.float32))
    with pytest.raises(ValueError, match="empty"):
        run.predict(data.images[:0])


def test_missing_or_broken_runs_raise(workdir):
    with pytest.raises(FileNotFoundError, match="no such run folder"):
        dsdnet.Run(workdir / "no-such-run")
    broken = workdir / "broken-run"
    broken.mkdir()
    (broken / "run.json").write_text("{ not json")
    with pytest.raises(ValueError, match="not a valid run file"):
        dsdnet.Run(broken)
    empty = workdir / "empty-run"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="run.json"):
        dsdnet.Run(empty)


def test_a_device_this_build_lacks_or_does_not_know_raises_value_error(run):
    # The package is built for the CPU (pip install ./python): wgpu is named, not built in.
    with pytest.raises(ValueError, match="no wgpu backend"):
        dsdnet.Run(run.path, device="wgpu")
    with pytest.raises(ValueError, match="unknown device 'gpu'"):
        dsdnet.Run(run.path, device="gpu")
    assert dsdnet.Run(run.path, device="cpu").image_shape == run.image_shape
