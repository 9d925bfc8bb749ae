"""A ShapeNet-sized car set (scripts/make_shapenet_scale.py) against the live sampler (issue 15).

    .venv/bin/python benchmarks/scale_bench.py --meshes /work/scratch-shapenet [--rounds 2]
        [--batch 8] [--train-batch 16] [--budget 96,24] [--batches 24] [--skip first-step,memory,...]

Four measurements, each printed as a Markdown table:

* ``import``: one ``Renderer.load`` per mesh, the full mesh and ``max_triangles=8000`` (the
  training default), cold (a fresh import cache folder: import, simplify, write) and warm (a
  hit), interleaved per mesh; the median per mesh and the cache entry's bytes.
* ``first-step``: ``orbitnet train --steps 1 --workers 0`` on the set, wall time of the whole
  command and its peak resident memory, with an empty import cache (cold) and then with the
  cache that run filled (warm), interleaved over rounds.
* ``memory``: a child process draws ``--batches`` live batches of ``--batch`` pairs from the
  set (warm import cache, no backgrounds), with and without the ``--budget`` MiB mesh budget,
  the full meshes and ``max_triangles=8000``: the pool's mesh bytes, the renderer's buffer
  capacity, loads and evictions, and the child's peak and final resident memory.
* ``views``: views/s of one ``render_orbits`` call of 2 x ``--import-meshes`` meshes x 9 views at 64x64, the
  full meshes against the same meshes at ``max_triangles=8000``, interleaved A, B, A, B.

On a busy machine read the ratios measured in one process, and the counts and bytes; the
absolute times are not the machine's.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from orbitnet.io import find_meshes
from orbitnet.render import Renderer

BUDGET = 8000  # TrainConfig.max_triangles' default
MIB = 2**20


def _rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def bench_import(files, rounds: int) -> None:
    r = Renderer(size=64)
    rows = {(label, kind): [] for label in ("full", f"max_triangles={BUDGET}") for kind in ("cold", "warm")}
    entry = {"full": [], f"max_triangles={BUDGET}": []}
    for _ in range(rounds):
        for path in files:
            for label, budget in (("full", None), (f"max_triangles={BUDGET}", BUDGET)):
                folder = tempfile.mkdtemp()
                for kind in ("cold", "warm"):
                    start = time.perf_counter()
                    ref = r.load(path, max_triangles=budget, cache=folder)
                    rows[label, kind].append(time.perf_counter() - start)
                    r.unload(ref)
                entry[label].append(sum(p.stat().st_size for p in Path(folder).rglob("*") if p.is_file()))
                shutil.rmtree(folder)
    print(f"\nimport, per mesh ({len(files)} meshes x {rounds} rounds; median)\n")
    print("| mesh | cold ms | warm ms | cold / warm | cache entry |\n|---|---:|---:|---:|---:|")
    for label in entry:
        cold, warm = (statistics.median(rows[label, k]) * 1000 for k in ("cold", "warm"))
        size = statistics.median(entry[label]) / MIB
        print(f"| {label} | {cold:.0f} | {warm:.0f} | {cold / warm:.1f}x | {size:.2f} MiB |", flush=True)


def _train(meshes: Path, cache: str, out: str, batch: int) -> tuple[float, int]:
    cmd = [sys.executable, "-m", "orbitnet", "train", "--meshes", str(meshes), "--steps", "1", "--workers", "0"]
    cmd += ["--batch-size", str(batch), "--preset", "cpu", "--split", "none", "--no-val", "--no-plots"]
    cmd += ["--no-tensorboard", "--no-progress", "--checkpoint-every", "0", "--out", out]
    env = dict(os.environ, ORBITNET_CACHE_DIR=cache)
    start = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - start
    if status != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.read().decode()[-2000:]}")
    return wall, usage.ru_maxrss


def bench_first_step(meshes: Path, rounds: int, batch: int) -> None:
    cold, warm = [], []
    for _ in range(rounds):
        cache, out = tempfile.mkdtemp(), tempfile.mkdtemp()
        try:
            cold.append(_train(meshes, cache, out + "/cold", batch))
            warm.append(_train(meshes, cache, out + "/warm", batch))
        finally:
            shutil.rmtree(cache)
            shutil.rmtree(out)
    print(f"\nfirst training step (orbitnet train --steps 1, batch {batch}, {rounds} rounds; median)\n")
    print("| import cache | wall s | peak RSS |\n|---|---:|---:|")
    for label, runs in (("empty (cold)", cold), ("filled (warm)", warm)):
        print(
            f"| {label} | {statistics.median(w for w, _ in runs):.1f} | "
            f"{statistics.median(m for _, m in runs) / 1024:.0f} MiB |",
            flush=True,
        )
    c, w = statistics.median(x for x, _ in cold), statistics.median(x for x, _ in warm)
    print(f"\ncold / warm: {c / w:.2f}x", flush=True)


def memory_child(meshes: Path, batch: int, batches: int, budget: int | None, max_triangles: int | None) -> None:
    """One child process: ``batches`` live batches; prints one JSON line."""
    from orbitnet.data import LiveOrbitData

    warnings.simplefilter("ignore")
    source = LiveOrbitData(
        batch_size=batch, meshes=meshes, background_prob=0.0, mesh_memory=budget, max_triangles=max_triangles, seed=1
    )
    source._ensure_renderer()
    base = _rss_kib()
    peak_bytes = half = 0
    for g in range(batches):
        source.make_batch(g)
        peak_bytes = max(peak_bytes, source._cache.stats()["bytes"])
        half = _rss_kib() if g == batches // 2 - 1 else half
    stats = source._cache.stats()
    end = _rss_kib()
    ctypes.CDLL("libc.so.6").malloc_trim(0)  # what of it is freed heap that glibc keeps
    stats.update(
        peak_bytes=peak_bytes,
        distinct=len(source._cache.sizes),
        rss_start_kib=base,
        rss_half_kib=half,
        rss_end_kib=end,
        rss_trimmed_kib=_rss_kib(),
        peak_rss_kib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
    )
    print(json.dumps(stats))


def bench_memory(meshes: Path, batch: int, batches: int, budgets: list, cache: str) -> None:
    print(f"\nmemory ({batches} batches of {batch} pairs, one process, warm import cache)\n")
    print(
        "| meshes | --mesh-memory | meshes drawn | resident | mesh bytes (peak) | buffer capacity | loads | "
        "evictions | RSS after set-up | half-way | at the end | after malloc_trim |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for max_triangles in (None, BUDGET):
        for mem in [None] + budgets:
            cmd = [sys.executable, __file__, "--child", "--meshes", str(meshes), "--batch", str(batch)]
            cmd += ["--batches", str(batches), "--budget", str(mem or 0), "--max-triangles", str(max_triangles or 0)]
            out = subprocess.run(cmd, env=dict(os.environ, ORBITNET_CACHE_DIR=cache), capture_output=True, text=True)
            label = "full" if max_triangles is None else f"max_triangles={max_triangles}"
            if out.returncode != 0:
                error = out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"
                print(f"| {label} | {mem} | refused: {error[:300]} |", flush=True)
                continue
            s = json.loads(out.stdout.strip().splitlines()[-1])
            print(
                f"| {label} | {mem or 'none'} | {s['distinct']} | {s['meshes']} | "
                f"{s['peak_bytes'] / MIB:.0f} MiB | {s['capacity_bytes'] / MIB:.0f} MiB | {s['loads']} | "
                f"{s['evictions']} | {s['rss_start_kib'] / 1024:.0f} MiB | {s['rss_half_kib'] / 1024:.0f} MiB | "
                f"{s['rss_end_kib'] / 1024:.0f} MiB | {s['rss_trimmed_kib'] / 1024:.0f} MiB |",
                flush=True,
            )


def bench_views(files, rounds: int) -> None:
    warnings.simplefilter("ignore")
    r = Renderer(size=64)
    sets = {
        "full": [r.load(f) for f in files],
        f"max_triangles={BUDGET}": [r.load(f, max_triangles=BUDGET) for f in files],
    }
    offsets = np.arange(9) * 40.0
    times = {k: [] for k in sets}
    for _ in range(rounds):
        for label, refs in sets.items():
            start = time.perf_counter()
            r.render_orbits(refs, azimuths=offsets, elevations=[20.0])
            times[label].append(time.perf_counter() - start)
    views = len(files) * len(offsets)
    triangles = {k: sum(m.triangles for m in refs) / len(refs) for k, refs in sets.items()}
    print(f"\nviews/s ({len(files)} meshes x {len(offsets)} views at 64x64, {rounds} rounds; median)\n")
    print("| meshes | mean triangles | views/s | vs full |\n|---|---:|---:|---:|")
    full = views / statistics.median(times["full"])
    for label in sets:
        speed = views / statistics.median(times[label])
        print(f"| {label} | {triangles[label]:,.0f} | {speed:.0f} | {speed / full:.2f}x |", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", type=Path, required=True, help="a set from scripts/make_shapenet_scale.py")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--view-rounds", type=int, default=5)
    p.add_argument("--batch", type=int, default=8, help="pairs per batch of the memory rows")
    p.add_argument("--train-batch", type=int, default=16, help="--batch-size of the first-step rows")
    p.add_argument("--batches", type=int, default=24)
    p.add_argument("--budget", default="96,24", help="MiB, the --mesh-memory of the memory rows (comma-separated)")
    p.add_argument("--import-meshes", type=int, default=6, help="meshes of the import and views rows")
    p.add_argument("--skip", default="", help="comma-separated: import, first-step, memory, views")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--max-triangles", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        memory_child(args.meshes, args.batch, args.batches, int(args.budget) or None, args.max_triangles or None)
        return
    files = find_meshes(args.meshes)
    skip = set(filter(None, args.skip.split(",")))
    total = sum(f.stat().st_size for f in files)
    print(f"{len(files)} meshes, {total / 1e9:.2f} GB of OBJ under {args.meshes}", flush=True)
    if "import" not in skip:
        bench_import(files[: args.import_meshes], args.rounds)
    if "first-step" not in skip:
        bench_first_step(args.meshes, args.rounds, args.train_batch)
    cache = tempfile.mkdtemp()  # warm for the memory rows (filled by their first child) and the views
    os.environ["ORBITNET_CACHE_DIR"] = cache  # not the user's cache
    try:
        if "memory" not in skip:
            bench_memory(args.meshes, args.batch, args.batches, [int(b) for b in args.budget.split(",")], cache)
        if "views" not in skip:
            bench_views(files[: 2 * args.import_meshes], args.view_rounds)
    finally:
        shutil.rmtree(cache)


if __name__ == "__main__":
    main()
