#!/usr/bin/env python3
"""The networks of `crates/models` rebuilt in PyTorch, timed like `dsdnet bench models`.

    python3 -m venv /tmp/torchvenv
    /tmp/torchvenv/bin/pip install torch==2.15.0 numpy
    cargo build --release -p dsdnet
    target/release/dsdnet bench models --task cutting
    /tmp/torchvenv/bin/python scripts/bench_pytorch.py --task cutting

The Linux x86_64 torch wheel on PyPI is built for CUDA and will not import without its
nvidia-* / cuda-* packages (`pip install --no-deps torch` fails at `import torch` with
"libcudart.so.13: cannot open shared object file"), so the full install above is needed even
for this CPU-only benchmark (about 4 GB in the venv; only the CPU is used).

Layer for layer the same networks as `models::Net` (net.rs) with the shapes of
`ModelConfig::for_dataset` (config.rs), the count head `classify` (as `dsdnet bench models`):

* compact: the image plus two coordinate channels (x and y in [-1, 1]); convolutions 16 4x4 /4,
  then 32, 64, 64 3x3 /2 padding 1, each followed by relu; the column
  and row means of the image per channel are concatenated to the flattened features (on
  colour images also 8 spatial soft-argmax keypoints of the first convolution's maps); one
  tanh layer of 256; DSDNet's latent of 8 per segment through a shared tanh decoder [64, 64].
  Loss: mean squared error of each head, summed over heads, padded slots masked out
  (`LossKind::HeadMeans`), plus the count's cross-entropy averaged over the batch. Adam,
  lr 1e-3, epsilon 1e-8, batch 32.
* paper: the authors' parallel pipelines (cutting: 128 10x10 -> 64 5x5; 128 20x20 -> 64 10x10
  -> 64 5x5; 32 (H-10)x20; 32 20x(W-10); pick-and-place: three pipelines of 5/3, 10/5/3 and
  20/10/5/3 kernels), every convolution followed by a 2x2 max-pool and relu; no coordinate
  channels nor profiles; tanh layers [1024, 1024, 1024, 512, 64] with dropout 0.2 before the
  last; DSDNet's latent of D per segment through a shared tanh decoder [256, 256, 256]. Loss:
  the sum of squared errors per sample plus the count term, averaged over the batch
  (`LossKind::Sum`), no masking. Adam, lr 1e-4, epsilon 5e-3, batch 10.
* CIMEDNet(=) and CIMEDNet(+) have one segment slot, no count head, no latent or decoder: the
  weights come straight from the trunk.

What is timed is what `training::bench::time_model` times: training images/s over `--steps`
steps (forward, loss, backward and Adam step at the preset's batch size, after one warm-up
step; the paper preset takes ceil(steps / 4) steps), and the median of `--repeats` batch-1
forward passes in eval mode without autograd (after one untimed pass). Inputs and targets are
random tensors of the right shapes (64 samples, as the Rust benchmark generates, batches taken
in the same rotating order); the timings do not depend on their values.

The paper rows run with the allocator settings `dsdnet bench models` and `dsdnet train` give
the paper preset (`limits::keep_all_freed_memory`: every block from one heap, up to 1 GiB of
freed memory kept), set the same way, through glibc's `mallopt`, before the first paper row.
Without them every 164 MB gradient of the dense layer comes as fresh pages, and PyTorch
trained the paper networks 1.2-1.5x slower on a 2-core VM (docs/performance.md);
`--plain-malloc` keeps the C library's defaults.

Measure on an idle machine: PyTorch's OpenMP threads wait for each other at every operation,
so with another busy process on the cores `--threads 2` can run ten times slower (burn's rayon
pool degrades far less).
"""
import argparse
import json
import math
import os
import sys
import time

try:
    import torch
    import torch.nn as nn
    import torch.nn.functional as F
except Exception as e:  # not installed, or a wheel without its CUDA libraries
    print(
        f"bench_pytorch.py needs PyTorch ({type(e).__name__}: {e}); install it into a virtual"
        " environment:\n"
        "    python3 -m venv /tmp/torchvenv\n"
        "    /tmp/torchvenv/bin/pip install torch==2.15.0 numpy\n"
        "and run this script with /tmp/torchvenv/bin/python",
        file=sys.stderr,
    )
    sys.exit(2)

# What `DatasetSpec::paper(task, ..)` and the task worlds give: image shape, DoFs, M, and the
# basis functions per DoF of each model's DMP (`spec.dmps.segment / cimednet_eq /
# cimednet_plus`).
TASKS = {
    "cutting": dict(
        image=(1, 100, 100), dofs=2, segments=2 * 7 + 1,
        n_bfs={"dsdnet": 20, "cimednet-eq": 300, "cimednet-plus": 1000},
    ),
    "pickplace-fixed": dict(
        image=(3, 150, 150), dofs=4, segments=8 * 3,
        n_bfs={"dsdnet": 2, "cimednet-eq": 48, "cimednet-plus": 1000},
    ),
    "pickplace-random": dict(
        image=(3, 150, 150), dofs=4, segments=8 * 3,
        n_bfs={"dsdnet": 2, "cimednet-eq": 48, "cimednet-plus": 1000},
    ),
}
MODELS = ["dsdnet", "cimednet-eq", "cimednet-plus"]
SAMPLES = 64  # `dsdnet bench models` generates 64 samples


def conv(channels, kernel, stride=1, padding=0):
    return dict(channels=channels, kernel=kernel, stride=stride, padding=padding)


def trunk_config(task, preset, image):
    """`TrunkConfig` of `ModelConfig::for_dataset` (compact) or `paper_trunk`."""
    c, h, w = image
    if preset == "compact":
        patch = min(max(min(h, w) // 25, 4), 8)  # `compact_convs`
        return dict(
            coord_channels=True,
            pipelines=[[conv(16, (patch, patch), patch, 0), conv(32, (3, 3), 2, 1),
                        conv(64, (3, 3), 2, 1), conv(64, (3, 3), 2, 1)]],
            max_pool=False, hidden=[256], dropout=0.0, profiles=True,
            keypoints=8 if c == 3 else 0,  # `COLOUR_KEYPOINTS`
        )

    def sq(channels, k):
        return conv(channels, (k, k))

    if task == "cutting":
        pipelines = [
            [sq(128, 10), sq(64, 5)],
            [sq(128, 20), sq(64, 10), sq(64, 5)],
            [conv(32, (h - 10, 20))],
            [conv(32, (20, w - 10))],
        ]
    else:
        pipelines = [
            [sq(128, 5), sq(64, 3)],
            [sq(128, 10), sq(64, 5), sq(64, 3)],
            [sq(128, 20), sq(64, 10), sq(64, 5), sq(64, 3)],
        ]
    return dict(coord_channels=False, pipelines=pipelines, max_pool=True,
                hidden=[1024, 1024, 1024, 512, 64], dropout=0.2, profiles=False, keypoints=0)


def model_config(task, kind, preset):
    t = TASKS[task]
    d = t["dofs"]
    latent, decoder = (8, [64, 64]) if preset == "compact" else (d, [256, 256, 256])
    return dict(
        kind=kind, preset=preset, image=t["image"],
        segments=t["segments"] if kind == "dsdnet" else 1,
        n_dofs=d, n_bfs=t["n_bfs"][kind], latent=latent, decoder=decoder,
        trunk=trunk_config(task, preset, t["image"]),
    )


class Trunk(nn.Module):
    """Parallel convolution pipelines, flattened and concatenated, then tanh layers."""

    def __init__(self, cfg, image):
        super().__init__()
        c_in = image[0] + (2 if cfg["coord_channels"] else 0)
        self.pipelines = nn.ModuleList()
        for layers in cfg["pipelines"]:
            convs, c = nn.ModuleList(), c_in
            for layer in layers:
                p = layer["padding"]
                convs.append(nn.Conv2d(c, layer["channels"], layer["kernel"],
                                       stride=layer["stride"], padding=(p, p)))
                c = layer["channels"]
            self.pipelines.append(convs)
        self.pool = nn.MaxPool2d(2, 2)
        self.max_pool = cfg["max_pool"]
        self.coord_channels = cfg["coord_channels"]
        self.profiles = cfg["profiles"]
        # Spatial soft-argmax over the first pipeline's first maps (`net::keypoints`).
        k = cfg["keypoints"]
        self.keypoints = nn.Linear(cfg["pipelines"][0][0]["channels"], k) if k else None
        # burn's Dropout returns its input unchanged when prob == 0.
        self.dropout = nn.Dropout(cfg["dropout"]) if cfg["dropout"] > 0 else nn.Identity()
        with torch.no_grad():  # the flattened size, from a dummy forward pass
            flat = self.features(torch.zeros(1, *image)).shape[1]
        self.fcs = nn.ModuleList()
        width = flat
        for h in cfg["hidden"]:
            self.fcs.append(nn.Linear(width, h))
            width = h
        self.width = width

    def features(self, x):
        b, _, h, w = x.shape
        profiles = [x.mean(2).flatten(1), x.mean(3).flatten(1)] if self.profiles else []
        if self.coord_channels:
            # Channel 0: x in [-1, 1] along the width; channel 1: y along the height.
            gx = torch.linspace(-1.0, 1.0, w, dtype=x.dtype).view(1, 1, 1, w).expand(b, 1, h, w)
            gy = torch.linspace(-1.0, 1.0, h, dtype=x.dtype).view(1, 1, h, 1).expand(b, 1, h, w)
            x = torch.cat([x, gx, gy], 1)
        flats, points = [], []
        for p, convs in enumerate(self.pipelines):
            y = x
            for i, c in enumerate(convs):
                y = c(y)
                if self.max_pool:
                    y = self.pool(y)
                y = F.relu(y)
                if (p, i) == (0, 0) and self.keypoints is not None:
                    points.append(self.soft_argmax(y))
            flats.append(y.flatten(1))
        return torch.cat(flats + profiles + points, 1)

    def soft_argmax(self, y):
        """Each keypoint map's expected x and y in [-1, 1], `(B, 2K)`."""
        b, c, h, w = y.shape
        logits = self.keypoints(y.permute(0, 2, 3, 1).reshape(b, h * w, c))
        p = torch.softmax(logits.transpose(1, 2), 2)  # (B, K, HW)
        gx = torch.linspace(-1.0, 1.0, w, dtype=y.dtype).repeat(h)
        gy = torch.linspace(-1.0, 1.0, h, dtype=y.dtype).repeat_interleave(w)
        return (p @ torch.stack([gx, gy], 1)).reshape(b, -1)

    def forward(self, x):
        z = self.features(x)
        last = len(self.fcs) - 1
        for i, fc in enumerate(self.fcs):
            if i == last:
                z = self.dropout(z)
            z = torch.tanh(fc(z))
        return z


class Net(nn.Module):
    """DSDNet (S = M slots, a count head, per-segment latents through one shared decoder) or
    CIMEDNet (S = 1, weights straight from the trunk)."""

    def __init__(self, cfg):
        super().__init__()
        self.trunk = Trunk(cfg["trunk"], cfg["image"])
        hk = self.trunk.width
        s, d, n = cfg["segments"], cfg["n_dofs"], cfg["n_bfs"]
        self.s, self.d, self.n, self.latent_width = s, d, n, cfg["latent"]
        self.segmented = cfg["kind"] == "dsdnet"
        self.decoder = nn.ModuleList()
        if self.segmented:
            self.count = nn.Linear(hk, s)  # CountHead::Classify
            self.latent = nn.Linear(hk, s * cfg["latent"])
            width = cfg["latent"]
            for h in cfg["decoder"]:
                self.decoder.append(nn.Linear(width, h))
                width = h
            w_in = width
        else:
            self.count = None
            self.latent = None
            w_in = hk
        self.y0 = nn.Linear(hk, s * d)
        self.goal = nn.Linear(hk, s * d)
        self.tau = nn.Linear(hk, s)
        self.w_out = nn.Linear(w_in, d * n)

    def forward(self, images):
        b = images.shape[0]
        s, d, n = self.s, self.d, self.n
        z = self.trunk(images)
        if self.latent is not None:
            # One decoder for all B*M segment latents, applied as rows.
            h = self.latent(z).reshape(b * s, self.latent_width)
            for layer in self.decoder:
                h = torch.tanh(layer(h))
            w = self.w_out(h).reshape(b, s, d, n)
        else:
            w = self.w_out(z).reshape(b, s, d, n)
        return dict(
            count=self.count(z) if self.count is not None else None,
            y0=self.y0(z).reshape(b, s, d),
            goal=self.goal(z).reshape(b, s, d),
            tau=self.tau(z),
            w=w,
        )


def loss_fn(out, t, kind):
    """`batch::loss` with the classify count head; `kind` is 'sum' or 'head-means'."""
    b = t["tau"].shape[0]
    weight = t["weight"]
    slots = weight.sum()
    _, s, d, n = t["w"].shape
    y0 = (out["y0"] - t["y0"]).square().sum(2) * weight
    goal = (out["goal"] - t["goal"]).square().sum(2) * weight
    w = (out["w"] - t["w"]).square().sum(3).sum(2) * weight
    tau = (out["tau"] - t["tau"]).square() * weight
    count = None
    if out["count"] is not None:
        logp = F.log_softmax(out["count"], 1)
        count = -logp.gather(1, t["count_class"]).sum()
    if kind == "sum":
        total = y0.sum() + goal.sum() + w.sum() + tau.sum()
        if count is not None:
            total = total + count
        return total / b
    total = (y0.sum() / (slots * d) + goal.sum() / (slots * d)
             + w.sum() / (slots * (d * n)) + tau.sum() / slots)
    if count is not None:
        total = total + count / b
    return total


# `TrainConfig::for_preset`: batch size, learning rate, Adam epsilon, loss, mask_padded.
TRAIN = {
    "compact": dict(batch=32, lr=1e-3, eps=1e-8, loss="head-means", mask_padded=True),
    "paper": dict(batch=10, lr=1e-4, eps=5e-3, loss="sum", mask_padded=False),
}


def random_data(cfg, mask_padded):
    """64 random samples: standardised images and scaled targets of the model's shapes."""
    s, d, n = cfg["segments"], cfg["n_dofs"], cfg["n_bfs"]
    counts = torch.randint(1, s + 1, (SAMPLES, 1))
    if mask_padded and cfg["kind"] == "dsdnet":
        weight = (torch.arange(s).view(1, s) < counts).float()
    else:
        weight = torch.ones(SAMPLES, s)
    return dict(
        images=torch.randn(SAMPLES, *cfg["image"]),
        y0=torch.randn(SAMPLES, s, d),
        goal=torch.randn(SAMPLES, s, d),
        w=torch.randn(SAMPLES, s, d, n),
        tau=torch.randn(SAMPLES, s),
        weight=weight,
        count_class=counts - 1,
    )


def cpu_ticks():
    """(steal, total) ticks of all CPUs from /proc/stat's `cpu` line, or None."""
    try:
        with open("/proc/stat") as f:
            line = next(l for l in f if l.startswith("cpu "))
        fields = [int(v) for v in line.split()[1:9]]
    except (OSError, StopIteration, ValueError):
        return None
    return (fields[7], sum(fields)) if len(fields) == 8 else None


def steal_percent(start):
    """`training::bench::CpuSteal::percent`: CPU time the hypervisor gave to other guests since
    `start` (from `cpu_ticks`), as a percentage of all CPU time, or None."""
    end = cpu_ticks()
    if start is None or end is None or end[1] <= start[1]:
        return None
    return 100.0 * max(end[0] - start[0], 0) / (end[1] - start[1])


# Untimed steps before the timed ones, as `training::bench::WARM_UP_STEPS`.
WARM_UP_STEPS = 2


def time_model(cfg, train, steps, repeats):
    """`training::bench::time_model`: training images/s and the median batch-1 latency."""
    ticks = cpu_ticks()
    torch.manual_seed(1)
    net = Net(cfg)
    parameters = sum(p.numel() for p in net.parameters())
    data = random_data(cfg, train["mask_padded"])
    b = min(train["batch"], SAMPLES)
    optim = torch.optim.Adam(net.parameters(), lr=train["lr"], betas=(0.9, 0.999),
                             eps=train["eps"])
    net.train()

    def step(k):
        rows = torch.tensor([(k * b + i) % SAMPLES for i in range(b)])
        x = data["images"][rows]
        t = {key: v[rows] for key, v in data.items() if key != "images"}
        loss = loss_fn(net(x), t, train["loss"])
        optim.zero_grad(set_to_none=True)
        loss.backward()
        optim.step()

    for k in range(WARM_UP_STEPS):
        step(k)
    steps = max(steps, 1)
    start = time.perf_counter()
    for k in range(WARM_UP_STEPS, WARM_UP_STEPS + steps):
        step(k)
    train_images_per_s = steps * b / (time.perf_counter() - start)

    net.eval()
    times = []
    with torch.no_grad():
        for k in range(max(repeats, 1) + 1):
            i = k % SAMPLES
            x = data["images"][i:i + 1]
            start = time.perf_counter()
            out = net(x)
            _ = out["y0"].numpy()  # CPU eager: the pass has finished
            if k > 0:
                times.append((time.perf_counter() - start) * 1e3)
    times.sort()
    return dict(parameters=parameters, train_images_per_s=train_images_per_s,
                batch_size=b, latency_ms=times[len(times) // 2],
                steal_percent=steal_percent(ticks))


def default_threads():
    """What rayon (burn's CPU backend) uses: RAYON_NUM_THREADS, else the usable cores."""
    env = os.environ.get("RAYON_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


# `limits::keep_all_freed_memory`: glibc's mallopt parameters and the values it sets
# (`HEAP_BLOCK_MAX` 32 MiB from the heap, no fresh mappings, one arena, `KEEP_ALL_FREED`
# 1 GiB of freed memory kept).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_MMAP_MAX, M_ARENA_MAX = -1, -3, -4, -8
KEEP_ALL_FREED = ((M_MMAP_THRESHOLD, 32 << 20), (M_MMAP_MAX, 0), (M_ARENA_MAX, 1),
                  (M_TRIM_THRESHOLD, 1 << 30))


def keep_all_freed_memory():
    """What `dsdnet bench models` does before a paper-preset row
    (`ModelConfig::keep_freed_memory`); whether the C library took every setting."""
    try:
        import ctypes
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return all([mallopt(p, v) == 1 for p, v in KEEP_ALL_FREED])


# The layers `conv::tests::timings` times (crates/kernels/src/conv.rs): input channels, output
# channels, input side, kernel, whether the input needs a gradient.
CONV_LAYERS = [(1, 128, 100, (10, 10), False), (128, 64, 45, (5, 5), True),
               (1, 128, 100, (20, 20), False), (128, 64, 40, (10, 10), True),
               (64, 64, 15, (5, 5), True), (1, 32, 100, (90, 20), False),
               (32, 64, 25, (3, 3), True)]


def time_conv_layers(batch=10, rounds=3):
    """Each layer alone through torch.nn.Conv2d: forward only, then forward and backward of
    the output's sum, at `batch` (ms, the mean of `rounds` after one warm-up), as
    `conv::tests::timings` prints them for dsdnet."""
    for c, o, side, kernel, grad_x in CONV_LAYERS:
        layer = torch.nn.Conv2d(c, o, kernel)
        x = torch.randn(batch, c, side, side, requires_grad=grad_x)
        layer(x).sum().backward()
        start = time.perf_counter()
        for _ in range(rounds):
            layer(x).sum().backward()
        both = (time.perf_counter() - start) / rounds * 1e3
        with torch.no_grad():
            start = time.perf_counter()
            for _ in range(rounds):
                layer(x)
            forward = (time.perf_counter() - start) / rounds * 1e3
        print(f"{c}->{o} {side}x{side} k{list(kernel)}: forward {forward:.1f} ms, "
              f"forward and backward {both:.1f} ms (batch {batch})", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="cutting", choices=sorted(TASKS))
    ap.add_argument("--preset", default="both", choices=["compact", "paper", "both"])
    ap.add_argument("--steps", type=int, default=20,
                    help="timed training steps per model (compact; paper takes a quarter)")
    ap.add_argument("--repeats", type=int, default=50, help="timed batch-1 forward passes")
    ap.add_argument("--threads", type=int, default=default_threads(),
                    help="intra-op threads (default: as rayon, RAYON_NUM_THREADS or the cores)")
    ap.add_argument("--plain-malloc", action="store_true",
                    help="keep glibc's allocator defaults for the paper preset too")
    ap.add_argument("--json", help="write the figures as JSON too")
    ap.add_argument("--conv-layers", action="store_true",
                    help="time the paper preset's convolutions alone instead, as "
                         "conv::tests::timings does (crates/kernels/src/conv.rs)")
    args = ap.parse_args()
    if args.steps < 1 or args.repeats < 1:
        ap.error("--steps and --repeats must be at least 1")
    if args.threads < 1:
        ap.error("--threads must be at least 1")
    torch.set_num_threads(args.threads)
    torch.set_num_interop_threads(1)
    torch.manual_seed(1)
    if args.conv_layers:
        print(f"{torch.get_num_threads()} thread(s)  [PyTorch {torch.__version__}]", flush=True)
        time_conv_layers()
        return
    presets = ["compact", "paper"] if args.preset == "both" else [args.preset]
    c, h, w = TASKS[args.task]["image"]
    print(f"{args.task} ([{c}, {h}, {w}] images), {torch.get_num_threads()} thread(s); "
          f"training: forward, backward and Adam step  [PyTorch {torch.__version__}]", flush=True)
    print(f"  {'model':<14} {'preset':<8} {'parameters':>12} {'batch':>6} "
          f"{'train img/s':>14} {'batch-1 ms':>16} {'steal %':>8}", flush=True)
    rows = []
    memory = "glibc defaults"
    for preset in presets:
        if preset == "paper" and not args.plain_malloc:
            memory = ("freed memory kept, as dsdnet's paper preset" if keep_all_freed_memory()
                      else "the C library's defaults (mallopt refused)")
            print(f"  paper preset, allocator: {memory}", flush=True)
        for kind in MODELS:
            cfg = model_config(args.task, kind, preset)
            steps = args.steps if preset == "compact" else math.ceil(args.steps / 4)
            t = time_model(cfg, TRAIN[preset], steps, args.repeats)
            steal = "-" if t["steal_percent"] is None else f"{t['steal_percent']:.1f}"
            print(f"  {kind:<14} {preset:<8} {t['parameters']:>12} {t['batch_size']:>6} "
                  f"{t['train_images_per_s']:>14.1f} {t['latency_ms']:>16.2f} {steal:>8}",
                  flush=True)
            rows.append(dict(task=args.task, model=kind, preset=preset, timing=t,
                             framework=f"pytorch {torch.__version__}", allocator=memory,
                             threads=torch.get_num_threads()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    main()
