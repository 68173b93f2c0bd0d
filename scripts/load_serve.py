#!/usr/bin/env python3
"""Load on `dsdnet serve`, loopback only, bounded in count and time (docs/serve.md).

Starts `dsdnet serve --addr 127.0.0.1:0` on a run, then measures `POST /predict` with the
run's own images: first one client sending one request at a time, then N concurrent clients
(each a thread with a persistent HTTP/1.1 connection), each phase for a fixed time. Prints
requests/s, p50/p99 latency, errors and the mean batch size, and the ratio of the two
throughputs; with --check it fails unless the concurrent phase reaches --min-ratio with zero
errors. Standard library only.

  python3 scripts/load_serve.py --task cutting --seconds 60 --clients 32 --check
  python3 scripts/load_serve.py --run runs/mine --data data/mine --seconds 20

Without --run it makes a small dataset and a 2-epoch run of the task in a temporary folder
(throughput does not depend on how well the run was trained).
"""
import argparse
import http.client
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def dsdnet_bin():
    return os.environ.get("DSDNET_BIN", str(ROOT / "target" / "release" / "dsdnet"))


def run(cmd):
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"error: {' '.join(cmd)}: {done.stderr.strip()}")
    return done.stdout


def make_run(task, work):
    """A dataset and a 2-epoch run of `task` under `work`."""
    data, out = work / "data", work / "run"
    run([dsdnet_bin(), "generate", "--task", task, "--count", "200", "--seed", "7",
         "--out", str(data), "--previews", "0"])
    run([dsdnet_bin(), "train", "--data", str(data), "--out", str(out), "--epochs", "2"])
    return out, data


def images_of(data, count, work):
    """The network inputs of the first `count` samples of `data`, as PNG bytes."""
    images = []
    for i in range(count):
        png = work / f"input-{i}.png"
        run([dsdnet_bin(), "show", "--data", str(data), "--index", str(i), "--input",
             "--out", str(png)])
        images.append(png.read_bytes())
    return images


def start_server(run_dir, extra):
    proc = subprocess.Popen(
        [dsdnet_bin(), "serve", "--run", str(run_dir), "--addr", "127.0.0.1:0", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if not line.startswith("listening on http://"):
        proc.kill()
        sys.exit(f"error: dsdnet serve did not start: {line}{proc.stderr.read()}")
    host, port = line.split("http://", 1)[1].split()[0].rsplit(":", 1)
    return proc, host, int(port)


class Client(threading.Thread):
    """Sends requests one after another on one connection until `stop_at`."""

    def __init__(self, host, port, images, query, stop_at, offset):
        super().__init__(daemon=True)
        self.host, self.port, self.images, self.query = host, port, images, query
        self.stop_at, self.offset = stop_at, offset
        self.latencies, self.errors, self.first_error = [], 0, None

    def run(self):
        conn = http.client.HTTPConnection(self.host, self.port, timeout=30)
        k = self.offset
        while time.perf_counter() < self.stop_at:
            body = self.images[k % len(self.images)]
            k += 1
            start = time.perf_counter()
            try:
                conn.request("POST", "/predict" + self.query, body=body,
                             headers={"Content-Type": "image/png"})
                resp = conn.getresponse()
                answer = json.loads(resp.read())
                if resp.status != 200 or "segments" not in answer:
                    raise RuntimeError(f"{resp.status}: {answer.get('error')}")
            except Exception as e:  # noqa: BLE001 - every failure counts as an error
                self.errors += 1
                self.first_error = self.first_error or str(e)
                conn.close()
                conn = http.client.HTTPConnection(self.host, self.port, timeout=30)
                continue
            self.latencies.append(time.perf_counter() - start)
        conn.close()


def info(host, port):
    conn = http.client.HTTPConnection(host, port, timeout=10)
    conn.request("GET", "/info")
    return json.loads(conn.getresponse().read())


def phase(host, port, images, clients, seconds, query):
    """`clients` concurrent clients for `seconds`: requests/s, latencies, errors, batch."""
    before = info(host, port)["stats"]
    stop_at = time.perf_counter() + seconds
    threads = [Client(host, port, images, query, stop_at, i) for i in range(clients)]
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    took = time.perf_counter() - start
    after = info(host, port)["stats"]
    lat = sorted(x for t in threads for x in t.latencies)
    errors = sum(t.errors for t in threads)
    first = next((t.first_error for t in threads if t.first_error), None)
    batches = after["batches"] - before["batches"]
    pct = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] * 1e3 if lat else float("nan")
    return {
        "clients": clients,
        "seconds": round(took, 2),
        "requests": len(lat),
        "requests_per_s": round(len(lat) / took, 1),
        "p50_ms": round(pct(0.50), 2),
        "p99_ms": round(pct(0.99), 2),
        "errors": errors,
        "first_error": first,
        "mean_batch": round((after["images"] - before["images"]) / batches, 2) if batches else 0,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, help="a trained run (default: a 2-epoch run made here)")
    ap.add_argument("--data", type=Path, help="the dataset whose images are sent (with --run)")
    ap.add_argument("--task", default="cutting",
                    choices=["cutting", "pickplace-fixed", "pickplace-random"])
    ap.add_argument("--clients", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--images", type=int, default=16, help="distinct images sent in turn")
    ap.add_argument("--query", default="", help="options, e.g. '?joining=stop'")
    ap.add_argument("--serve-arg", action="append", default=[], help="a flag for dsdnet serve")
    ap.add_argument("--check", action="store_true", help="fail below --min-ratio or on errors")
    ap.add_argument("--min-ratio", type=float, default=3.0)
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    if not 1 <= args.clients <= 256 or not 0 < args.seconds <= 600 or not 1 <= args.images <= 256:
        sys.exit("error: --clients 1..256, --seconds up to 600 and --images 1..256")
    if (args.run is None) != (args.data is None):
        sys.exit("error: give --run and --data together (or neither)")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        run_dir, data = (args.run, args.data) if args.run else make_run(args.task, work)
        images = images_of(data, args.images, work)
        proc, host, port = start_server(run_dir, args.serve_arg)
        try:
            task = info(host, port)["run"]["task"]
            one = phase(host, port, images, 1, args.seconds, args.query)
            many = phase(host, port, images, args.clients, args.seconds, args.query)
        finally:
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=60)
    ratio = many["requests_per_s"] / max(one["requests_per_s"], 1e-9)
    report = {"task": task, "cores": os.cpu_count(), "one_client": one,
              "concurrent": many, "ratio": round(ratio, 2), "server_exit": proc.returncode}
    for name, r in (("1 client", one), (f"{args.clients} clients", many)):
        print(f"{task}, {name}: {r['requests_per_s']} requests/s, p50 {r['p50_ms']} ms, "
              f"p99 {r['p99_ms']} ms, {r['errors']} errors, mean batch {r['mean_batch']}"
              f" ({r['requests']} requests in {r['seconds']} s)")
    print(f"{task}: {ratio:.2f}x the requests/s of one client; server: {out.strip().splitlines()[-1]}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    failed = []
    if args.check:
        if ratio < args.min_ratio:
            failed.append(f"{ratio:.2f}x is below {args.min_ratio}x")
        for r in (one, many):
            if r["errors"]:
                failed.append(f"{r['errors']} errors with {r['clients']} client(s): {r['first_error']}")
        if proc.returncode != 0:
            failed.append(f"the server exited with {proc.returncode}: {err.strip()}")
    if failed:
        sys.exit("error: " + "; ".join(failed))


if __name__ == "__main__":
    main()
