"""Says whose fault a fuzz finding is, from the sanitizer report of the input run alone.

usage: classify.py REPORT     prints "hdf5: <why>" or "ours: <why>"; exit 0 for hdf5, 1 for ours

Debian's HDF5 (1.10.8, not instrumented) faults, or spins, while it decodes some damaged file
metadata. A finding is HDF5's only when all of these hold:
  - it is a SEGV caused by a read, a heap-buffer-overflow or heap-use-after-free READ, a
    memcpy-param-overlap, or a libFuzzer timeout;
  - the stack of the fault (for a timeout, the one printed at the alarm) is inside libhdf5 from
    its first frame outside libc, the sanitizer runtime and libFuzzer, and that libhdf5 part
    passes through one of DECODING: HDF5 loading metadata from the file;
  - for a heap error, every block the report names was allocated (and, for a use-after-free,
    freed) by libhdf5.
A loop of ours over HDF5 calls would also be caught inside libhdf5 at the alarm, but not inside
DECODING on every finding: our loops only look up names and read attributes of decoded objects.
Anything else (a write, a stack-buffer-overflow, which only our instrumented frames can have, a
leak, an out-of-memory, an uncaught exception, an abort, a fault elsewhere) is ours.
"""
import re
import sys

# "#3 0x7f.. in H5Aexists (/lib/.../libhdf5_serial.so.103+0x5c350)", "#1 0x7f..  (/lib/...)",
# "#5 0x55.. in layerscope::f(long) /src/dem_core/src/h5_util.hpp:90:7": function, location.
FRAME = re.compile(r"^\s+#(\d+) 0x[0-9a-f]+ (?:in (.*?) )?\s*(\(.*\)|\S*/\S*)\s*$")
RUNTIME = ("__interceptor_", "___interceptor_", "__asan", "__sanitizer", "__mem", "__str",
           "malloc", "calloc", "realloc", "free", "operator new", "operator delete", "memcpy",
           "memmove", "fuzzer::")
# HDF5 decoding file metadata, as seen in the findings so far: the metadata cache loading an
# entry (object headers, local and global heaps, B-trees), an object header's messages, the
# table of attributes H5Aiterate2 builds, an object read out of the global heap (the bytes of a
# variable-length string, copied by the length the heap states).
DECODING = ("H5C_protect", "H5O__msg_iterate_real", "H5A__attr_release_table", "H5HG_read")


def stacks(lines):
    """The report's stacks, in order (each starts at frame #0): lists of (function, location)."""
    out = []
    for line in lines:
        m = FRAME.match(line)
        if m:
            if m.group(1) == "0":
                out.append([])
            if out:
                out[-1].append((m.group(2) or "", m.group(3)))
    return out


def is_runtime(fn, loc):
    return (fn.startswith(RUNTIME) or "libc.so" in loc or "/sysdeps/" in loc
            or loc.startswith("string/"))


def hdf5_part(stack):
    """The frames from the first one outside the runtimes while they are in libhdf5."""
    frames = [(fn, loc) for fn, loc in stack if not is_runtime(fn, loc)]
    part = []
    for fn, loc in frames:
        if "libhdf5" not in loc:
            break
        part.append(fn)
    return part, (frames[0] if frames else ("", ""))


def block_origins(lines, header):
    """For each stack after a line containing `header`: whether its first frame outside the
    allocator is in libhdf5."""
    out = []
    for i, l in enumerate(lines):
        if header in l:
            st = stacks(lines[i + 1:])
            _, (fn, loc) = hdf5_part(st[0]) if st else ([], ("", ""))
            out.append(("libhdf5" in loc, fn or loc))
    return out


def classify(text):
    lines = text.splitlines()
    timeout = any("ERROR: libFuzzer: timeout" in l for l in lines)
    err = next((l for l in lines if "ERROR: AddressSanitizer:" in l), None)
    if timeout:
        kind = "timeout"
    elif err is None:
        return "ours", "not an AddressSanitizer memory error (leak, OOM, exception, abort)"
    else:
        kind = err.split("ERROR: AddressSanitizer:")[1].split()[0].rstrip(":")
        read = any("caused by a READ" in l or l.startswith("READ of size") for l in lines)
        if kind not in ("SEGV", "heap-buffer-overflow", "heap-use-after-free",
                        "memcpy-param-overlap") or (kind != "memcpy-param-overlap" and not read):
            return "ours", f"{kind}, {'a read' if read else 'not a read'}"
    st = stacks(lines)
    if not st:
        return "ours", f"{kind} with no stack in the report"
    part, (fn, loc) = hdf5_part(st[0])
    if not part:
        return "ours", f"{kind} in {fn or loc or 'an unknown place'}"
    named = next((f for f in part if f), "an unnamed function")
    if not any(f in DECODING for f in part):
        return "ours", f"{kind} in libhdf5 ({named}) but not while it decodes file metadata"
    if kind in ("heap-buffer-overflow", "heap-use-after-free", "memcpy-param-overlap"):
        blocks = block_origins(lines, "allocated by thread")
        if kind == "heap-use-after-free":
            freed = block_origins(lines, "freed by thread")
            if not freed:
                return "ours", f"{kind} in libhdf5 of memory freed by an unknown caller"
            blocks += freed
        if not blocks:
            return "ours", f"{kind} in libhdf5 of memory of unknown origin"
        for in_hdf5, where in blocks:
            if not in_hdf5:
                return "ours", f"{kind} in libhdf5 of memory allocated or freed by {where}"
    return "hdf5", f"{kind} inside libhdf5 ({named}) while it decodes file metadata"


if __name__ == "__main__":
    who, why = classify(open(sys.argv[1], errors="replace").read())
    print(f"{who}: {why}")
    sys.exit(0 if who == "hdf5" else 1)
