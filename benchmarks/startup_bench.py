#!/usr/bin/env python
"""Start-up cost of the importer helper and of the Python module, builds side by side.

For each build (``--build LABEL=DIR``, twice or more: ``DIR`` holds ``orbit_import`` and a package
folder ``orbitnet/`` with ``_render*.so``, its ``bin/`` and an empty ``__init__.py``), measured in
one process, interleaved (A, B, A, B, ...), each row ``--rounds`` times:

* ``orbit_import`` started with no arguments (it prints its usage and exits): the dynamic loader's
  work alone;
* ``orbit_import MESH`` into a pipe: one isolated import (assimp, textures decoded);
* ``import orbitnet._render`` of the build's module (loaded by its file), against
  ``python -c 'import numpy'`` (the module imports numpy);
* shared libraries: ``ldd`` lines of each binary, and the libraries the started process had
  mapped (``/proc/PID/maps`` read while it waits on its standard input);
* with ``--loads``: ``Renderer.load(MESH, cache=False)`` in this process, isolated through each
  build's ``orbit_import`` and in-process (the orbitnet this interpreter imports).

Times are the median of the rounds (wall clock, ``time.perf_counter`` around ``subprocess.run``),
resident memory the child's peak (``ru_maxrss`` from ``os.wait4``). On a busy machine read the
ratios between builds, not the absolute times.

Usage::

    python benchmarks/startup_bench.py --build before=DIR_A --build after=DIR_B [--mesh PATH] [--rounds 15] [--loads]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MESH = ROOT.parent / "shared" / "data" / "torcs-cars" / "155-DTM" / "155-DTM.acc"


def timed(cmd: list[str]) -> tuple[float, int]:
    """Wall seconds and peak resident KiB of one run of ``cmd`` (its output discarded)."""
    start = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    elapsed = time.perf_counter() - start
    p.returncode = os.waitstatus_to_exitcode(status)
    return elapsed, usage.ru_maxrss


def ldd_count(path: Path) -> int:
    out = subprocess.run(["ldd", str(path)], capture_output=True, text=True, check=True).stdout
    return sum(1 for line in out.splitlines() if line.strip())


def mapped_libraries(cmd: list[str]) -> int:
    """Shared objects mapped by ``cmd`` once it waits on its standard input."""
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        assert p.stdout is not None
        p.stdout.readline()  # the child says it is ready
        libs = set()
        for line in Path(f"/proc/{p.pid}/maps").read_text().splitlines():
            parts = line.split()
            if len(parts) >= 6 and ".so" in parts[5]:
                libs.add(parts[5])
        return len(libs)
    finally:
        p.kill()
        p.wait()


def import_module(build: Path) -> str:
    """Python code that imports the build's ``orbitnet/_render*.so`` as ``orbitnet._render`` by its
    file (an editable install's finder would otherwise redirect the name to the installed one)."""
    so = next((build / "orbitnet").glob("_render*.so"))
    return (
        "import importlib.machinery as m, importlib.util as u; "
        f"l = m.ExtensionFileLoader('orbitnet._render', {str(so)!r}); "
        "l.exec_module(u.module_from_spec(u.spec_from_loader('orbitnet._render', l)))"
    )


def per_file_loads(builds: list[tuple[str, Path]], mesh: str, rounds: int) -> None:
    """``Renderer.load(mesh, cache=False)`` in this process: isolated through each build's
    ``orbit_import`` (the helper's wire format is the same in every build) and in-process."""
    import orbitnet.render as render  # the orbitnet this interpreter imports (its module, its in-process path)

    r = render.Renderer(size=64)
    modes = [(f"isolated, {label} helper", str(d / "orbit_import")) for label, d in builds] + [("in-process", None)]
    times: dict[str, list[float]] = {m: [] for m, _ in modes}
    for _ in range(rounds):
        for mode, helper in modes:
            if helper:
                render.import_helper_path = lambda h=helper: h  # Renderer.load asks for it on each call
            start = time.perf_counter()
            ref = r.load(mesh, isolate=helper is not None, cache=False)
            times[mode].append(time.perf_counter() - start)
            r.unload(ref)
    base = statistics.median(times["in-process"])
    print(f"Renderer.load({Path(mesh).name}, cache=False), {rounds} rounds interleaved, medians:")
    for mode, v in times.items():
        print(f"  {mode:28s} {statistics.median(v) * 1000:7.1f} ms ({statistics.median(v) / base:5.2f}x in-process)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", action="append", required=True, metavar="LABEL=DIR")
    ap.add_argument("--mesh", default=str(DEFAULT_MESH), help="mesh for the per-file import (default 155-DTM)")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--loads", action="store_true", help="also time Renderer.load through each build's helper")
    args = ap.parse_args()
    builds = [(b.split("=", 1)[0], Path(b.split("=", 1)[1]).resolve()) for b in args.build]
    py = args.python
    ready = "import sys; print('ready', flush=True); sys.stdin.read()"
    rows: dict[str, dict[str, list[tuple[float, int]]]] = {}
    for _ in range(args.rounds):
        for label, d in builds:
            r = rows.setdefault(label, {})
            r.setdefault("orbit_import (usage)", []).append(timed([str(d / "orbit_import")]))
            r.setdefault("orbit_import MESH", []).append(timed([str(d / "orbit_import"), args.mesh]))
            r.setdefault("import orbitnet._render", []).append(timed([py, "-c", import_module(d)]))
            r.setdefault("import numpy (reference)", []).append(timed([py, "-c", "import numpy"]))
    print(f"{args.rounds} rounds, interleaved; medians (wall ms, peak resident MiB)")
    base = builds[0][0]
    for name in rows[base]:
        cells = []
        for label, _ in builds:
            t = statistics.median(x[0] for x in rows[label][name]) * 1000
            m = statistics.median(x[1] for x in rows[label][name]) / 1024
            b = statistics.median(x[0] for x in rows[base][name]) * 1000
            cells.append(f"{label}: {t:7.1f} ms {m:6.1f} MiB ({b / t:4.2f}x {base})")
        print(f"  {name:28s} " + " | ".join(cells))
    for label, d in builds:
        so = next((d / "orbitnet").glob("_render*.so"))
        maps = mapped_libraries([py, "-c", import_module(d) + "; " + ready])
        numpy_maps = mapped_libraries([py, "-c", "import numpy; " + ready])
        print(
            f"  {label}: ldd orbit_import {ldd_count(d / 'orbit_import')} lines, ldd _render {ldd_count(so)} lines; "
            f"shared objects mapped after import orbitnet._render {maps} (import numpy alone {numpy_maps})"
        )
    if args.loads:
        per_file_loads(builds, args.mesh, args.rounds)


if __name__ == "__main__":
    main()
