"""Where the MD's CPU time goes, by compiled function, with Linux perf (issue 12).

numba's machine code has no symbols perf can read.  This script runs an MD workload and
then writes ``/tmp/perf-<pid>.map`` (perf's map for JIT code): the symbols of the ELF
objects in numba's cache (``nm`` of the ``.nbc`` files of ``_kernels.run`` and
``_kernels.rebuild``, the kernels Python calls; the helpers they call are linked into
those objects), placed at the address numba reports for each kernel.  Run it under perf:

    PYTHONPATH=src perf record -F 999 -o /tmp/md.perf python3 benchmarks/perf_md_functions.py \\
        [--case ellipsoids] [--n 1000] [--collisions 6e5]
    perf report -i /tmp/md.perf --stdio --sort sym

The map is written after the run, while the process is still alive, so perf report
finds it.  Needs ``nm`` (binutils) and a cache filled by an earlier run of this tree.
The shares are of all samples of the process (imports and loading the cache included).
"""

import argparse
import glob
import os
import pickle
import re
import subprocess
import sys
import tempfile
import time

from jamcert.md import _kernels as K
from jamcert.md import generate_packing

CASES = {"ellipses": dict(dim=2, ratio=2.0, mixture="binary"),
         "ellipsoids": dict(dim=3, semiaxes=[1.5, 1.22, 1.0], mixture="mono")}


def _elf(obj):
    if isinstance(obj, bytes) and obj[:4] == b"\x7fELF":
        return obj
    if isinstance(obj, (tuple, list)):
        for x in obj:
            found = _elf(x)
            if found:
                return found
    return None


def _short(sym):
    """The Python name in a numba-mangled symbol (``..._kernels15_ellipsoid_timeB..``)."""
    m = re.search(r"(?:_kernels|pw)(\d+)([A-Za-z_]\w*)", sym)
    name = m.group(2)[:int(m.group(1))] if m else sym[:40]
    if sym.startswith("_ZN7cpython"):
        return "cpython_wrapper." + name
    return ("cfunc." + name) if sym.startswith("cfunc") else name


def write_perf_map(kernels=("run", "rebuild")):
    cache_dir = os.path.join(os.path.dirname(K.__file__), "__pycache__")
    rows = []
    for name in kernels:
        disp = getattr(K, name)
        line = disp.py_func.__code__.co_firstlineno
        files = sorted(glob.glob(os.path.join(cache_dir, f"_kernels.{name}-{line}.*.nbc")),
                       key=os.path.getmtime)
        for cres in disp.overloads.values():
            anchor = cres.fndesc.llvm_func_name
            addr = cres.library.get_pointer_to_function(anchor)
            for path in reversed(files):
                elf = _elf(pickle.loads(open(path, "rb").read()))
                if elf is None:
                    continue
                with tempfile.NamedTemporaryFile(suffix=".o") as fh:
                    fh.write(elf)
                    fh.flush()
                    out = subprocess.run(["nm", "-S", "--defined-only", fh.name],
                                         capture_output=True, text=True, check=True).stdout
                syms = [(int(p[0], 16), int(p[1], 16), p[3]) for p in
                        (ln.split() for ln in out.splitlines()) if len(p) == 4 and p[2] in "tTW"]
                base = [off for off, _, s in syms if s == anchor]
                if not base:
                    continue
                rows += [(addr - base[0] + off, size, f"{_short(s)}@{name}")
                         for off, size, s in syms]
                break
    path = f"/tmp/perf-{os.getpid()}.map"
    with open(path, "w") as fh:
        for a, size, s in sorted(set(rows)):
            fh.write(f"{a:x} {size:x} {s}\n")
    return path, len(rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", choices=list(CASES), default="ellipsoids")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--pressure", type=float, default=1e3)
    ap.add_argument("--collisions", type=float, default=6e5)
    args = ap.parse_args()
    kw = dict(CASES[args.case])
    d = kw.pop("dim")
    generate_packing(20, d, target_pressure=10.0, rng=0, final_collisions=10, check=False, **kw)
    c0 = time.process_time()
    _, _, _, st = generate_packing(args.n, d, target_pressure=args.pressure, rng=1,
                                   check=False, max_collisions=int(args.collisions),
                                   final_collisions=0, **kw)
    cpu = time.process_time() - c0
    coll = st["collisions"]
    print(f"{args.n} {args.case}: {coll} collisions, {1e6 * cpu / coll:.2f} CPU µs each")
    print("per collision:", {k: round(v / coll, 2) for k, v in st["profile"].items()})
    path, n = write_perf_map()
    print(f"{path}: {n} symbols", file=sys.stderr)


if __name__ == "__main__":
    main()
