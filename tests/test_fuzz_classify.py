"""fuzz/classify.py on real sanitizer reports (tests/fuzz_reports/, README there): each hdf5_*
report is HDF5's own fault (exit 0), each ours_* one is ours (exit 1)."""
import os
import subprocess
import sys

here = os.path.dirname(os.path.abspath(__file__))
classify = os.path.join(here, "..", "fuzz", "classify.py")
reports = os.path.join(here, "fuzz_reports")
bad = 0
names = sorted(n for n in os.listdir(reports) if n.endswith(".txt"))
for name in names:
    r = subprocess.run([sys.executable, classify, os.path.join(reports, name)],
                       capture_output=True, text=True)
    want = 0 if name.startswith("hdf5_") else 1
    ok = r.returncode == want
    bad += not ok
    verdict = "ok  " if ok else "FAIL"
    print(f"{verdict} {name}: {r.stdout.strip()} (exit {r.returncode}, want {want})")
assert len(names) == 8, names
sys.exit(1 if bad else 0)
