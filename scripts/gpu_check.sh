#!/usr/bin/env bash
# The GPU path on a machine that has a GPU (issue 20), in under 5 minutes after the build:
# builds with the wgpu feature, runs the wgpu test with the paper preset required
# (DSDNET_WGPU_PAPER=1), trains, resumes, predicts and evaluates a small run through the CLI
# on wgpu, and prints `dsdnet bench models --device wgpu --preset both` beside the CPU's.
#
#   bash scripts/gpu_check.sh [OUT]      (OUT: where the figures go, default gpu-check/;
#                                         GPU_CHECK_STEPS: timed steps per bench row, 20)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-gpu-check}
mkdir -p "$out"
export CARGO_TERM_COLOR=never
command -v vulkaninfo >/dev/null && vulkaninfo --summary 2>/dev/null | grep -E "deviceName|driverName|apiVersion" | tee "$out/adapters.txt" || true

echo "== build (--features wgpu)"
cargo build --release -p dsdnet --features wgpu
echo "== wgpu test, paper preset required"
# A failure here is reported at the end; the figures below are still taken.
failed=0
DSDNET_WGPU_PAPER=1 cargo test --release -p training --features wgpu --test wgpu -- --nocapture --test-threads 1 \
  >"$out/test.txt" 2>&1 || failed=1
grep -E "^test |test result|epoch |same weights|trained on|refused" "$out/test.txt" || true

bin=target/release/dsdnet
work=$(mktemp -d)
echo "== CLI on wgpu: generate, train 2 epochs, reload the finished run, predict, evaluate"
$bin generate --task cutting --count 60 --seed 3 --out "$work/data"
$bin train --data "$work/data" --out "$work/run" --device wgpu --epochs 2
$bin train --data "$work/data" --out "$work/run" --device wgpu --resume
$bin predict --run "$work/run" --image "$work/data/previews/sample-00000.png" --out "$work/m.csv" --device wgpu
$bin evaluate --run "$work/run" --out "$work/eval-wgpu.json" --device wgpu
$bin evaluate --run "$work/run" --out "$work/eval-cpu.json"
cp "$work/eval-wgpu.json" "$work/eval-cpu.json" "$out/"

echo "== bench: wgpu, then the CPU"
steps=${GPU_CHECK_STEPS:-20}
$bin bench models --task cutting --preset both --device wgpu --steps "$steps" --json "$out/bench-wgpu-cutting.json" | tee "$out/bench-wgpu-cutting.txt"
$bin bench models --task pickplace-random --preset both --device wgpu --steps "$steps" --json "$out/bench-wgpu-pickplace.json" | tee "$out/bench-wgpu-pickplace.txt"
$bin bench models --task cutting --preset compact --device cpu --steps "$steps" | tee "$out/bench-cpu-cutting.txt"
echo "figures in $out/"
if [ "$failed" = 1 ]; then
  echo "the wgpu test failed (with the paper preset required): see $out/test.txt" >&2
  exit 1
fi
