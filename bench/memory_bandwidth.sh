#!/usr/bin/env bash
# The memory system's limits the DEM engine runs against: streaming read, copy (read + write) and
# a dependent random walk, over arrays far larger than the last-level cache, on 1 and 2 threads.
# Written in plain C with OpenMP (no Debian package measures exactly these three), compiled with
# the machine's gcc on the fly.
#   bash bench/memory_bandwidth.sh [ROUNDS=3] [MIB=1024]
# read: sum of a double array (8 accumulators, so no chain of adds limits it); copy: b = 1.5 a,
# counted as the bytes read plus written; walk: one load after another along a random cycle
# through an index array of MIB/16 (ns per load: the latency of a miss to memory).
set -euo pipefail
rounds=${1:-3} mib=${2:-1024}
grep -m1 'model name' /proc/cpuinfo
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/bw.c" <<'C'
#include <omp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
int main(int argc, char** argv) {
  const size_t n = (size_t)atol(argv[1]) << 17;  /* MiB of doubles */
  const int rounds = atoi(argv[2]);
  double *a = aligned_alloc(64, n * 8), *b = aligned_alloc(64, n * 8);
  const size_t lines = n / 8;  /* the walk: a random cycle through an index array of n/8 */
  uint32_t* next = malloc(lines * sizeof *next);
  if (!a || !b || !next) return 1;
#pragma omp parallel for
  for (size_t i = 0; i < n; ++i) a[i] = (double)(i & 1023), b[i] = 0.0;
  uint32_t* perm = malloc(lines * sizeof *perm);
  for (size_t i = 0; i < lines; ++i) perm[i] = (uint32_t)i;
  uint64_t s = 88172645463325252ull;
  for (size_t i = lines - 1; i > 0; --i) {
    s ^= s << 13, s ^= s >> 7, s ^= s << 17;
    const size_t k = s % (i + 1);
    const uint32_t t = perm[i];
    perm[i] = perm[k], perm[k] = t;
  }
  for (size_t i = 0; i < lines; ++i) next[perm[i]] = perm[(i + 1) % lines];
  free(perm);
  for (int r = 1; r <= rounds; ++r) {
    for (int threads = 1; threads <= 2; ++threads) {
      omp_set_num_threads(threads);
      double t0 = now(), sum = 0.0;
#pragma omp parallel for reduction(+ : sum)
      for (size_t i = 0; i < n; i += 8)
        sum += ((a[i] + a[i + 1]) + (a[i + 2] + a[i + 3])) + ((a[i + 4] + a[i + 5]) + (a[i + 6] + a[i + 7]));
      const double t1 = now();
#pragma omp parallel for
      for (size_t i = 0; i < n; ++i) b[i] = 1.5 * a[i];
      const double t2 = now();
      const size_t steps = 4000000;
      double walk_ns = 0.0;
#pragma omp parallel reduction(+ : walk_ns)
      {
        uint32_t k = (uint32_t)(omp_get_thread_num() * (lines / 2));
        const double w0 = now();
        for (size_t q = 0; q < steps; ++q) k = next[k];
        walk_ns += (now() - w0) / steps * 1e9 / threads + (k == 0xffffffffu);
      }
      printf("round %d, %d thread(s): read %.1f GB/s, copy %.1f GB/s, walk %.0f ns per load (%g)\n", r,
             threads, n * 8 / (t1 - t0) / 1e9, 2.0 * n * 8 / (t2 - t1) / 1e9, walk_ns, sum + b[n / 2]);
    }
  }
  return 0;
}
C
gcc -O2 -march=native -fopenmp "$dir/bw.c" -o "$dir/bw"
"$dir/bw" "$mib" "$rounds"
