#!/usr/bin/env bash
# X-ray reduction benchmark on full detector frames (1536 × 864, 16 bit): 52 frames (Ti-6Al-4V)
# and 520 frames (Al-10Si-Mg) per baseline/sample stack, 10 darks. For each: raw read of the files
# from the page cache (cat > /dev/null), `layerscope xray invert` (reduce + invert + write), and the
# numpy + tifffile sum, then our sum alone (bench_stack_sum), in ROUNDS alternating rounds
# (default 3). Needs ~3 GB in $BENCH_DIR (default /tmp/layerscope-xray-bench).
# Usage: [ROUNDS=3] [EXTRA=--no-checksums] bench/xray_bench.sh [build-dir]
set -euo pipefail
EXTRA=${EXTRA:-}  # e.g. EXTRA=--no-checksums
ROUNDS=${ROUNDS:-3}
build=$(cd "${1:-build}" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
fixtures=$here/../fixtures
ls=$build/cli/layerscope
work=${BENCH_DIR:-/tmp/layerscope-xray-bench}
mkdir -p "$work"
cd "$work"
[ -f truth.h5 ] || /usr/bin/python3 - <<'PY'
import h5py, numpy as np
rng = np.random.default_rng(1)
t = np.clip(50 + 20 * rng.standard_normal((864, 1536)), 0, None).astype(np.float32)
with h5py.File("truth.h5", "w") as f:
    g = f.create_group("layers/truth"); g["depth"] = t; g.attrs["pixel_size_um"] = 15.5
PY
run_case() {  # name config frames
  local name=$1 cfg=$2 n=$3
  mkdir -p "$name"
  if [ ! -f "$name/sample.tif" ]; then
    "$ls" -q xray simulate -c "$cfg" --truth truth.h5 -o "$name" --dark-frames 10 \
      --baseline-frames "$n" --sample-frames "$n" --seed 1 >/dev/null
  fi
  local files=("$name/dark.tif" "$name/baseline.tif" "$name/sample.tif")
  local bytes; bytes=$(cat "${files[@]}" | wc -c)
  local frames=$((10 + 2 * n))
  cat "${files[@]}" > /dev/null  # warm the page cache
  local r
  for r in $(seq "$ROUNDS"); do
    echo "  round $r"
    local t0 t1
    t0=$(date +%s.%N); cat "${files[@]}" > /dev/null; t1=$(date +%s.%N)
    local t_cat; t_cat=$(echo "$t1 - $t0" | bc -l)
    t0=$(date +%s.%N)
    /usr/bin/time -f "%M" -o "$name/rss.txt" "$ls" -q xray invert -c "$cfg" --dark "${files[0]}" \
      --baseline "${files[1]}" --sample "${files[2]}" -o "$name/layer.h5" --force $EXTRA > "$name/invert.txt"
    t1=$(date +%s.%N)
    local t_inv; t_inv=$(echo "$t1 - $t0" | bc -l)
    local numpy_line; numpy_line=$(/usr/bin/python3 "$here/xray_numpy.py" "${files[@]}")
    printf '%-10s %4d frames %7.0f MB | cat %6.2f s (%6.0f MB/s) | layerscope %6.2f s (%6.0f MB/s, %6.1f frames/s, peak RSS %s MB) | ratio %.2f\n' \
      "$name" "$frames" "$(echo "$bytes/1000000" | bc -l)" "$t_cat" "$(echo "$bytes/1000000/$t_cat" | bc -l)" \
      "$t_inv" "$(echo "$bytes/1000000/$t_inv" | bc -l)" "$(echo "$frames/$t_inv" | bc -l)" \
      "$(( $(cat "$name/rss.txt") / 1024 ))" "$(echo "$t_inv/$t_cat" | bc -l)"
    echo "           $numpy_line"
    local sum_line t_sum; sum_line=$("$build/bench/bench_stack_sum" "${files[@]}")
    t_sum=$(echo "$sum_line" | sed -E 's/.* in ([0-9.]+) s .*/\1/')
    printf '           %s | ratio to cat %.2f\n' "$sum_line" "$(echo "$t_sum/$t_cat" | bc -l)"
  done
  grep "median uncertainty" "$name/invert.txt" | sed 's/^/           /'
  /usr/bin/python3 - "$name/layer.h5" truth.h5 <<'PY'
import sys, h5py, numpy as np
g = h5py.File(sys.argv[1])["layers/layer"]
t = h5py.File(sys.argv[2])["layers/truth/depth"][...]
v = g["valid"][...].astype(bool)
e = (g["depth"][...] - t)[v]
s = g["uncertainty"][...][v]
print(f"           full frame vs truth: bias {e.mean():+.4f} um, RMS error {np.sqrt((e**2).mean()):.4f} um, "
      f"RMS stated sigma {np.sqrt((s**2).mean()):.4f} um, valid {v.sum()}/{v.size}")
PY
}
run_case ti64_52 "$fixtures/xray/ti64.toml" 52
run_case alsimg_520 "$fixtures/xray/alsimg.toml" 520
