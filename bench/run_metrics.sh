#!/usr/bin/env bash
# Metrics benchmark: layerscope (Google Benchmark) next to plain numpy, in the same run, one core.
# Usage: bench/run_metrics.sh [build-dir]     (build with -DLAYERSCOPE_BUILD_BENCH=ON, the default)
set -euo pipefail
build=${1:-build}
here=$(cd "$(dirname "$0")" && pwd)
echo "== layerscope (bench_metrics) =="
OMP_NUM_THREADS=1 "$build/bench/bench_metrics" --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true --benchmark_min_time=0.5 2>/dev/null | grep -E 'median|Benchmark'
echo "== numpy, one thread (OMP/OPENBLAS threads pinned to 1) =="
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 /usr/bin/python3 "$here/psd_numpy.py" 15
