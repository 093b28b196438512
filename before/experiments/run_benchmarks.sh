#!/usr/bin/env bash
# Runs every benchmark script once and collects the JSON results in one folder.
# Usage: experiments/run_benchmarks.sh OUT_DIR [script ...]
# On the GPU machine the same scripts run unchanged; JAX picks the backend.
set -u
out="${1:-out/bench}"
shift || true
mkdir -p "$out"
scripts=("$@")
if [ ${#scripts[@]} -eq 0 ]; then
  scripts=(bench_render bench_sim bench_planar_slices bench_quadtree bench_templates bench_baselines)
fi
here="$(cd "$(dirname "$0")" && pwd)"
for s in "${scripts[@]}"; do
  echo "=== $s ($(date -u +%H:%M:%S))"
  start=$(date +%s)
  python3 "$here/$s.py" --out "$out/$s.json" ${BENCH_ARGS:-} 2>&1 | tail -40
  echo "=== $s took $(( $(date +%s) - start )) s"
done
