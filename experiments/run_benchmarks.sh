#!/usr/bin/env bash
# Runs every benchmark script once, at its full size, and collects the JSON results in one
# folder (each script's own --out file). Exits non-zero if any script failed, naming it.
# Usage: experiments/run_benchmarks.sh OUT_DIR [script ...]
#   BENCH_ARGS="--quick" experiments/run_benchmarks.sh out/bench    # smaller sizes
#   BENCH_ARGS="--smoke" experiments/run_benchmarks.sh out/smoke    # does each one run?
#   PYTHON=/work/venv/bin/python experiments/run_benchmarks.sh out/bench
# On the GPU machine the same scripts run unchanged; JAX picks the backend.
set -u
out="${1:-out/bench}"
shift || true
mkdir -p "$out"
scripts=("$@")
here="$(cd "$(dirname "$0")" && pwd)"
if [ ${#scripts[@]} -eq 0 ]; then
  scripts=()
  for f in "$here"/bench_*.py; do
    scripts+=("$(basename "$f" .py)")
  done
fi
python="${PYTHON:-python3}"
failed=()
for s in "${scripts[@]}"; do
  echo "=== $s ($(date -u +%H:%M:%S))"
  start=$(date +%s)
  outarg=()  # --out only where the script takes it (it prints its numbers either way)
  if grep -q '"--out"' "$here/$s.py"; then outarg=(--out "$out/$s.json"); fi
  # shellcheck disable=SC2086  # BENCH_ARGS is a list of options
  "$python" "$here/$s.py" "${outarg[@]}" ${BENCH_ARGS:-} > "$out/$s.log" 2>&1
  status=$?
  tail -40 "$out/$s.log"
  echo "=== $s took $(( $(date +%s) - start )) s, exit $status"
  [ "$status" -eq 0 ] || failed+=("$s")
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "failed: ${failed[*]} (logs in $out)"
  exit 1
fi
