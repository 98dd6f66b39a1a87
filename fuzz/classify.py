"""Says whose fault a fuzz finding is, from the sanitizer report of the input run alone.

usage: classify.py REPORT     prints "hdf5: <why>" or "ours: <why>"; exit 0 for hdf5, 1 for ours

Debian's HDF5 (1.10.8, not instrumented) reads past its own buffers on some damaged object
headers. A finding is HDF5's only when all of these hold:
  - the report is a READ: a SEGV caused by a read, a heap-buffer-overflow / use-after-free READ,
    or a memcpy between overlapping parts of one heap block;
  - the faulting access's first frame outside libc and the sanitizer runtime is in libhdf5;
  - for a heap error, the memory was allocated by libhdf5 (its first frame outside the allocator).
A timeout is HDF5's when the stack libFuzzer prints at the alarm is inside libhdf5 (found: H5Aread
of a string spinning in H5HG__protect on a damaged global heap): our loops over HDF5 calls are
bounded by the links and attributes the file holds, which in a fuzz input take milliseconds.
Anything else (a write, a stack-buffer-overflow, which only our instrumented frames can have, a
leak, an out-of-memory, a timeout in our code, an uncaught exception, an abort) is ours.
"""
import re
import sys

# "#3 0x7f.. in H5Aexists (/lib/.../libhdf5_serial.so.103+0x5c350)", "#1 0x7f..  (/lib/...)",
# "#5 0x55.. in layerscope::f(long) /src/dem_core/src/h5_util.hpp:90:7": function, location.
FRAME = re.compile(r"^\s+#(\d+) 0x[0-9a-f]+ (?:in (.*?) )?\s*(\(.*\)|\S*/\S*)\s*$")
RUNTIME = ("__interceptor_", "__asan", "__sanitizer", "__memcpy", "__memmove", "__mem", "__str",
           "malloc", "calloc", "realloc", "free", "operator new", "memcpy", "memmove", "fuzzer::")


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


def first_real(stack):
    """The first frame that is neither libc nor the sanitizer runtime."""
    for fn, loc in stack:
        if fn.startswith(RUNTIME) or "libc.so" in loc or "/sysdeps/" in loc or "string/" in loc:
            continue
        return fn, loc
    return "", ""


def classify(text):
    lines = text.splitlines()
    if any("ERROR: libFuzzer: timeout" in l for l in lines):
        st = stacks(lines)
        fn, loc = first_real(st[0]) if st else ("", "")
        if "libhdf5" in loc:
            return "hdf5", f"timeout inside libhdf5 ({fn or 'an unnamed function'})"
        return "ours", f"timeout in {fn or loc or 'an unknown place'}"
    err = next((l for l in lines if "ERROR: AddressSanitizer:" in l), None)
    if err is None:
        return "ours", "not an AddressSanitizer memory error (leak, OOM, exception, abort)"
    kind = err.split("ERROR: AddressSanitizer:")[1].split()[0].rstrip(":")
    # (memcpy-param-overlap: a copy between two parts of one buffer, no write past it)
    read = kind == "memcpy-param-overlap" or any(
        "caused by a READ" in l or l.startswith("READ of size") for l in lines)
    kinds = ("SEGV", "heap-buffer-overflow", "heap-use-after-free", "memcpy-param-overlap")
    if not read or kind not in kinds:
        return "ours", f"{kind}, {'read' if read else 'not a read'}"
    st = stacks(lines)
    if not st:
        return "ours", "no stack in the report"
    fn, loc = first_real(st[0])
    if "libhdf5" not in loc:
        return "ours", f"{kind} read in {fn or loc}"
    if kind != "SEGV":
        alloc = next((i for i, l in enumerate(lines) if "allocated by thread" in l), None)
        if alloc is None:
            return "ours", f"{kind} read in libhdf5 of memory of unknown origin"
        a_fn, a_loc = first_real(stacks(lines[alloc + 1:])[0])
        if "libhdf5" not in a_loc:
            return "ours", f"{kind} read in libhdf5 of memory allocated by {a_fn or a_loc}"
    whose = "" if kind == "SEGV" else " of memory it allocated"
    return "hdf5", f"{kind} read inside libhdf5 ({fn or 'an unnamed function'}){whose}"


if __name__ == "__main__":
    who, why = classify(open(sys.argv[1], errors="replace").read())
    print(f"{who}: {why}")
    sys.exit(0 if who == "hdf5" else 1)
