#!/usr/bin/env bash
# `pip install .` from the repository into a fresh virtual environment (Debian's python3 with its
# site packages, for numpy), then the installed module against the CLI on a fixture. Needs
# scikit-build-core: importable already (a system package, or its source on PYTHONPATH), or from
# PyPI (pinned to 0.10.7, the version this was verified with); skipped (77) with a message when
# it cannot be had.
# usage: pip_install.sh SOURCE_DIR   (environment: LAYERSCOPE, FIXTURES)
set -euo pipefail
src=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
/usr/bin/python3 -m venv --system-site-packages "$work/venv"
pip=("$work/venv/bin/pip" --disable-pip-version-check -q)
if ! "$work/venv/bin/python" -c "import scikit_build_core" 2>/dev/null &&
   ! "${pip[@]}" install --timeout 30 'scikit-build-core==0.10.7' >"$work/skb.log" 2>&1; then
  echo "SKIPPED: scikit-build-core cannot be installed from PyPI here:" >&2
  tail -3 "$work/skb.log" >&2
  exit 77
fi
"${pip[@]}" install --no-build-isolation "$src" --config-settings=build-dir="$work/build"
cd "$work"
"$work/venv/bin/python" - "$FIXTURES/maps/ti64_set.h5" <<'PY'
import json, os, subprocess, sys
import layerscope
assert os.path.dirname(layerscope.__file__).endswith("site-packages"), layerscope.__file__
m = layerscope.read_map(sys.argv[1] + ":layer_1")
ref = json.loads(subprocess.run([os.environ["LAYERSCOPE"], "metrics", "--json", sys.argv[1] + ":layer_1"],
                                check=True, capture_output=True, text=True).stdout)["layers"][0]
assert layerscope.metrics(m)["mean_um"] == ref["mean_um"]
print("ok: pip-installed", layerscope.__file__, "mean", ref["mean_um"])
PY
