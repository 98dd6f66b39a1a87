# Shared by the CLI case scripts: a work directory removed at exit, and the assertions.
# Environment (set by tests/CMakeLists.txt): LAYERSCOPE (binary), FIXTURES, PY (/usr/bin/python3),
# HELPERS (this directory).
set -u
case_name=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
ls_=("$LAYERSCOPE")
set_=$FIXTURES/maps/ti64_set.h5
tif=$FIXTURES/maps/ti64_layer_1.tif

fail() { echo "FAIL: $*" >&2; exit 1; }
# expect_rc CODE CMD...: runs CMD, checks its exit code, keeps stderr in $work/err
expect_rc() {
  local want=$1; shift
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  [ "$rc" -eq "$want" ] || { cat "$work/out" "$work/err" >&2; fail "exit code $rc, expected $want: $*"; }
}
err_has() { grep -qF -- "$1" "$work/err" || { cat "$work/err" >&2; fail "stderr lacks '$1'"; }; }
out_has() { grep -qF -- "$1" "$work/out" || { cat "$work/out" >&2; fail "stdout lacks '$1'"; }; }
no_file() { [ ! -e "$1" ] || fail "$1 was written"; }
only_entries() {  # no stray temporaries in the work dir
  local n; n=$(ls -A "$work" | grep -vE '^(out|err)$' | wc -l)
  [ "$n" -eq "$1" ] || { ls -A "$work" >&2; fail "expected $1 entries in the work dir, found $n"; }
}

