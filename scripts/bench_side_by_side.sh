#!/bin/bash
# dsdnet (burn flex) and PyTorch on the same networks in one sitting, 2 threads each:
# cutting and pickplace-random with the compact preset, cutting with the paper preset.
# Run it on a quiet machine (PyTorch's OpenMP threads slow down by half or more when another
# process holds a core). Needs `cargo build --release` and a PyTorch venv:
#   python3 -m venv /tmp/torchvenv && /tmp/torchvenv/bin/pip install torch==2.15.0 numpy
#   bash scripts/bench_side_by_side.sh [/tmp/torchvenv/bin/python] [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-/tmp/torchvenv/bin/python}
OUT=${2:-target/bench-side-by-side}
mkdir -p "$OUT"
export RAYON_NUM_THREADS=2 OMP_NUM_THREADS=2
for task in cutting pickplace-random; do
  echo "--- dsdnet $task compact (load $(cut -d' ' -f1 /proc/loadavg))"
  target/release/dsdnet bench models --task "$task" --preset compact --json "$OUT/dsdnet-$task-compact.json"
  echo "--- pytorch $task compact (load $(cut -d' ' -f1 /proc/loadavg))"
  "$PY" scripts/bench_pytorch.py --task "$task" --preset compact --threads 2 --json "$OUT/pytorch-$task-compact.json"
done
echo "--- dsdnet cutting paper"
target/release/dsdnet bench models --task cutting --preset paper --steps 8 --repeats 5 --json "$OUT/dsdnet-cutting-paper.json"
echo "--- pytorch cutting paper"
"$PY" scripts/bench_pytorch.py --task cutting --preset paper --steps 8 --repeats 5 --threads 2 --json "$OUT/pytorch-cutting-paper.json"
