"""Training throughput: live-rendered pairs against the same training fed from memory.

Runs the real training loop (``orbitnet.train.Trainer``, cpu preset unless --preset) twice in
one process, for the same number of steps:

* **live**: ``LiveOrbitData`` (procedural cars, photo backgrounds, continuous azimuths) read
  through a DataLoader with ``--workers`` worker processes, rendering every batch on demand;
* **memory**: a preloaded in-memory batch of identical shapes handed over at every step (no
  rendering, no I/O: the ceiling that hiding the renderer behind compute can reach).

Prints samples/s (pairs per second) for both and their ratio; the issue's target is live at
least 0.95x memory. ``--json OUT`` writes the figures.

It also prints where the time goes: the CPU time of one training step (cores busy during the
memory run x its seconds a step) and of making one batch (``LiveOrbitData.make_batch`` in this
process after the runs, one torch thread as in a DataLoader worker), split into render,
backgrounds, composite, augment and other (``--batch-cpu`` below). When the memory run
already keeps every core busy, live training cannot beat ``step / (step + batch)`` of the memory
figure however the work overlaps: that bound is printed next to the measured ratio.

    .venv/bin/python benchmarks/train_bench.py [--steps 60] [--workers 1] [--batch-size 16]

``--compare LIST`` measures instead the cost of one training step (the loop's update on one
in-memory batch, no data or hooks) under variants of the torch settings against the baseline
(contiguous memory, eager, 2 threads): ``threads1``, ``flush_denormal``, ``no_mkldnn``,
``channels_last`` (the trainer's ``memory_format``), ``channels_last_inputs`` (with it, the inputs
in that layout too, as the trainer gives them), ``compile`` (the trainer's ``compile="inductor"``)
and ``bf16`` (CPU autocast), or ``a+b`` combinations. Every variant runs in this process, each
block of steps right beside a baseline block, alternating which goes first; the figures are the
median over the rounds of baseline / variant, with the first losses of each from the same state
(how far its numbers move). The machine may be shared: read the ratios, not the times.

    .venv/bin/python benchmarks/train_bench.py --compare all --rounds 8 --steps 3

``--batch-cpu`` measures instead the CPU time of one live batch (``make_batch``, one torch thread,
``time.process_time``: all threads of this process, llvmpipe's included), split into render,
backgrounds (the photo crops), composite, augment (``--augment`` options) and other, for this
code and for the baseline: ``orbitnet/backgrounds.py`` as it was at commit ``BASELINE``, read
from git and swapped in (the pool and ``composite_batch``), in alternating blocks of ``--steps``
batches. It checks that both give the same bytes, and prints the CPU time of a training step and
the ``step / (step + batch)`` bound of each (the step on one thread: its work, without the
spinning of a second thread that a busy machine inflates). CPU time is less disturbed than wall
time by other work on the machine, but not immune to it: read the ratios.

    .venv/bin/python benchmarks/train_bench.py --batch-cpu --rounds 6 --steps 5
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import types

import torch


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=60, help="timed steps per mode (default 60)")
    p.add_argument("--warmup", type=int, default=10, help="untimed steps first (default 10)")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--workers", type=int, default=1, help="DataLoader workers for live rendering (default 1)")
    p.add_argument("--preset", default="cpu", choices=["cpu", "paper"])
    p.add_argument("--json", help="write the figures to this file")
    p.add_argument(
        "--compare",
        metavar="LIST",
        help=f"instead: the cost of a training step under variants of the torch settings against the "
        f"baseline, interleaved in this process (comma list of {', '.join(VARIANTS)}, or 'all')",
    )
    p.add_argument("--rounds", type=int, default=7, help="alternating rounds of --compare (default 7)")
    p.add_argument(
        "--batch-cpu",
        action="store_true",
        help="instead: the CPU time of one live batch by part, this code against the baseline, interleaved",
    )
    p.add_argument("--augment", default="", help="NAME=STRENGTH,... of the live data (orbitnet.augment.Augment)")
    p.add_argument("--backgrounds", help="folder of background photographs (default: scikit-image's)")
    return p.parse_args()


class InMemory:
    """The same batch every step (cloned tensors are not needed: the trainer does not write them)."""

    def __init__(self, batch):
        self.batch = batch

    def __iter__(self):
        while True:
            yield self.batch


def timed_run(data, steps: int, warmup: int, batch_size: int, workers: int, preset: str, out: str):
    """Samples/s over the last ``steps`` of a ``warmup + steps`` run (one log row per step)."""
    from orbitnet.model import OrbitNetConfig
    from orbitnet.train import TrainConfig, Trainer

    cfg = TrainConfig(
        steps=warmup + steps,
        batch_size=batch_size,
        workers=workers,
        out=out,
        progress=False,
        tensorboard=False,
        plots=False,
        checkpoint_every=0,
        log_every=1,
        device="cpu",
    )
    trainer = Trainer(cfg, OrbitNetConfig.preset(preset), data=data)
    cpu, wall = time.process_time(), time.perf_counter()
    trainer.fit()
    cores = (time.process_time() - cpu) / (time.perf_counter() - wall)  # this process's threads only
    rows = trainer.history  # one row per step: elapsed_s is cumulative training time
    seconds = rows[-1]["elapsed_s"] - rows[warmup - 1]["elapsed_s"]
    wait = sum(r["data_wait"] for r in rows[warmup:]) / steps
    return steps * batch_size / seconds, wait, cores, seconds / steps


def batch_cpu_seconds(data, batches: int = 10) -> tuple[float, dict]:
    """CPU seconds (all threads of this process, llvmpipe's included) to make one batch, and
    those of each part of it (:data:`PARTS`)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in a DataLoader worker
    try:
        data.make_batch(0)  # the renderer and the first meshes
        clock = PartClock()
        with clock.timing(data):
            for i in range(1, batches + 1):
                data.make_batch(i)
        return sum(clock.seconds.values()) / batches, {k: v / batches for k, v in clock.seconds.items()}
    finally:
        torch.set_num_threads(threads)


# -- the CPU time of one live batch, by part --------------------------------------------------

#: The parts of ``LiveOrbitData.make_batch`` that ``--batch-cpu`` times (each exclusive of the others).
PARTS = ("render", "backgrounds", "composite", "augment", "other")
#: The commit whose ``orbitnet/backgrounds.py`` is ``--batch-cpu``'s baseline: the crops and the
#: compositing before they were made cheaper (issue 15, section 3).
BASELINE = "1766d432389f57bb96e998ec50a203a58d3f1edd"


class PartClock:
    """Exclusive CPU seconds of the parts of ``make_batch``, from wrappers around the functions
    that do them: time inside a wrapped call is its part's, less that of wrapped calls inside it."""

    def __init__(self):
        self.seconds = dict.fromkeys(PARTS, 0.0)
        self._stack: list[str] = []
        self._mark = 0.0

    def wrap(self, fn, part: str):
        def timed(*args, **kwargs):
            now = time.process_time()
            if self._stack:
                self.seconds[self._stack[-1]] += now - self._mark
            self._stack.append(part)
            self._mark = now
            try:
                return fn(*args, **kwargs)
            finally:
                now = time.process_time()
                self.seconds[self._stack.pop()] += now - self._mark
                self._mark = now

        return timed

    @contextlib.contextmanager
    def timing(self, data):
        """``data``'s batches timed by part: its methods and the modules' compositing wrapped."""
        import orbitnet.augment
        import orbitnet.data

        patched = [
            (data, "make_batch", "other"),
            (data, "_render", "render"),
            (data, "_background_crops", "backgrounds"),
            (orbitnet.data, "composite_batch", "composite"),
            (orbitnet.augment, "composite_batch", "composite"),
            (orbitnet.data, "augmented_batch", "augment"),
            (orbitnet.augment.Augment, "draw", "augment"),
        ]
        saved = [(obj, name, obj.__dict__.get(name)) for obj, name, _ in patched]
        try:
            for obj, name, part in patched:
                setattr(obj, name, self.wrap(getattr(obj, name), part))
            yield self
        finally:
            for obj, name, old in saved:
                if old is None:
                    delattr(obj, name)  # an instance's bound method: the class's again
                else:
                    setattr(obj, name, old)


def baseline_backgrounds(commit: str = BASELINE) -> types.ModuleType:
    """``orbitnet/backgrounds.py`` as it was at ``commit`` (read from git), as a module of the package."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = "orbitnet/backgrounds.py"
    source = subprocess.run(
        ["git", "show", f"{commit}:{path}"], cwd=root, capture_output=True, text=True, check=True
    ).stdout
    module = types.ModuleType("orbitnet._baseline_backgrounds")
    module.__package__ = "orbitnet"  # its relative imports are the package's
    exec(compile(source, f"{commit[:10]}:{path}", "exec"), module.__dict__)
    return module


@contextlib.contextmanager
def _backgrounds_of(data, module, pool):
    """``data`` cropping with ``pool`` and compositing with ``module.composite_batch``."""
    import orbitnet.augment
    import orbitnet.data

    saved = data.backgrounds, orbitnet.data.composite_batch, orbitnet.augment.composite_batch
    data.backgrounds = pool
    orbitnet.data.composite_batch = orbitnet.augment.composite_batch = module.composite_batch
    try:
        yield
    finally:
        data.backgrounds, orbitnet.data.composite_batch, orbitnet.augment.composite_batch = saved


def _folder(pool):
    """The folder a pool was made from, None for scikit-image's photographs."""
    return None if pool.source == "scikit-image photographs" else pool.source


def _digest(batch) -> str:
    m = hashlib.sha256()
    for name in ("x1", "x2", "target1", "target2", "steps", "theta1", "theta2", "elevation", "pose_diff"):
        m.update(getattr(batch, name).numpy().tobytes())
    return m.hexdigest()


def batch_cpu_by_part(data, rounds: int, batches: int) -> dict:
    """CPU milliseconds of one batch by part for this code and the baseline, in alternating
    blocks of ``batches`` (the same batch indices for both); raises if their bytes differ."""
    import orbitnet.backgrounds

    old = baseline_backgrounds()
    impls = {
        "baseline": (old, old.BackgroundPool(_folder(data.backgrounds))),
        "current": (orbitnet.backgrounds, data.backgrounds),
    }
    seconds = {name: [] for name in impls}  # per block: dict of part -> seconds a batch
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in a DataLoader worker
    try:
        for r in range(-1, rounds):  # round -1: warm-up (renderer, meshes, photos decoded)
            digests = {}
            for name in ("baseline", "current") if r % 2 == 0 else ("current", "baseline"):
                clock = PartClock()
                with _backgrounds_of(data, *impls[name]), clock.timing(data):
                    digests[name] = [_digest(data.make_batch(1 + g)) for g in range(batches)]
                if r >= 0:
                    seconds[name].append({k: v / batches for k, v in clock.seconds.items()})
            if digests["baseline"] != digests["current"]:
                raise SystemExit("train_bench --batch-cpu: this code's batches differ from the baseline's")
    finally:
        torch.set_num_threads(threads)
    result = {}
    for name, blocks in seconds.items():
        result[name] = {k: 1000 * statistics.median(b[k] for b in blocks) for k in PARTS}
        result[name]["total"] = 1000 * statistics.median(sum(b.values()) for b in blocks)
    totals = [sum(b.values()) / sum(c.values()) for b, c in zip(seconds["baseline"], seconds["current"])]
    result["speedup_median"], result["speedup_min"], result["speedup_max"] = (
        statistics.median(totals),
        min(totals),
        max(totals),
    )
    return result


# -- the cost of one training step under variants of the torch settings ----------------------

#: The variants ``--compare`` measures against the baseline (the trainer's defaults); ``a+b``
#: combines two.
VARIANTS = ("threads1", "flush_denormal", "no_mkldnn", "channels_last", "channels_last_inputs", "compile", "bf16")


@contextlib.contextmanager
def _settings(variant: str):
    """The process-wide torch settings of a variant, restored afterwards."""
    threads, mkldnn, parts = torch.get_num_threads(), torch.backends.mkldnn.enabled, variant.split("+")
    try:
        if "threads1" in parts:
            torch.set_num_threads(1)
        if "no_mkldnn" in parts:
            torch.backends.mkldnn.enabled = False
        if "flush_denormal" in parts:
            torch.set_flush_denormal(True)
        if "bf16" in parts:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                yield
        else:
            yield
    finally:
        torch.set_num_threads(threads)
        torch.backends.mkldnn.enabled = mkldnn
        torch.set_flush_denormal(False)


def step_trainer(variant: str, batch, batch_size: int, preset: str, out: str):
    """A trainer set up as ``variant`` has it, and the batch it trains on.

    The baseline is the trainer as it was before these settings: contiguous memory, eager;
    ``channels_last`` and ``compile`` go through the trainer's own options (``memory_format``,
    ``compile``, whose fallback to eager on a failed compilation is the trainer's too).
    """
    import dataclasses

    from orbitnet.model import OrbitNetConfig
    from orbitnet.train import TrainConfig, Trainer

    parts = variant.split("+")
    cfg = TrainConfig(
        steps=1,
        batch_size=batch_size,
        workers=0,
        out=out,
        progress=False,
        tensorboard=False,
        plots=False,
        device="cpu",
        memory_format="channels_last" if "channels_last" in parts else "contiguous",
        compile="inductor" if "compile" in parts else "none",
    )
    trainer = Trainer(cfg, OrbitNetConfig.preset(preset), data=InMemory(batch))
    if "channels_last_inputs" in parts:
        cl = {k: getattr(batch, k).contiguous(memory_format=torch.channels_last) for k in ("x1", "x2")}
        batch = dataclasses.replace(batch, **cl)
    return trainer, batch


def train_steps(trainer, batch, steps: int, variant: str) -> list:
    """``steps`` updates of the trainer on ``batch`` (the loop's step without data or hooks); the losses."""
    losses = []
    with _settings(variant):
        for _ in range(steps):
            trainer.optimizer.zero_grad(set_to_none=True)
            total, terms, _ = trainer.objective(batch, None, 1)
            total.backward()
            trainer.optimizer.step()
            trainer.scheduler.step()
            losses.append(terms["total"])
    return losses


def compare(batch, variants, rounds: int, steps: int, batch_size: int, preset: str, tmp: str) -> dict:
    """Seconds a step of each variant against the baseline, interleaved in this process.

    First the losses of ``steps`` updates from the same initial state and RNG (how far each
    variant's first three move from the baseline's: later ones amplify any difference, as training
    on one batch is chaotic); then ``rounds`` rounds, each timing ``steps`` steps of every variant
    right after (or before, alternately) ``steps`` of the baseline: the speed-up is the median over
    the rounds of baseline / variant of those neighbouring blocks.
    """
    names = ("baseline", *variants)
    runs, drift = {}, {}
    for name in names:
        torch.manual_seed(0)
        runs[name] = step_trainer(name, batch, batch_size, preset, os.path.join(tmp, name))
        torch.manual_seed(1)
        losses = train_steps(*runs[name], steps, name)  # also the warm-up (compilation)
        first = zip(losses[:3], drift.get("baseline_losses", losses))  # later steps amplify any difference
        drift[name] = max(abs(a - b) / abs(b) for a, b in first)
        if name == "baseline":
            drift["baseline_losses"] = losses
        print(f"  {name}: losses {', '.join(f'{v:.6g}' for v in losses)}", flush=True)
    drift.pop("baseline_losses")
    # Each variant's block right beside a baseline block, in alternating order: the load that other
    # processes put on the machine changes over seconds, and a ratio of neighbours cancels most of it.
    times = {name: [] for name in names}
    for r in range(rounds):
        for name in variants:
            for which in ("baseline", name) if r % 2 == 0 else (name, "baseline"):
                t0 = time.perf_counter()
                train_steps(*runs[which], steps, which)
                times[which].append((time.perf_counter() - t0) / steps)
    result = {}
    for i, name in enumerate(names):
        # The baseline block beside each of this variant's blocks (round r, variant i - 1).
        beside = [times["baseline"][r * len(variants) + i - 1] for r in range(rounds)] if i else times[name]
        ratios = [b / v for b, v in zip(beside, times[name])]
        result[name] = {
            "step_s_median": statistics.median(times[name]),
            "speedup_median": statistics.median(ratios),
            "speedup_min": min(ratios),
            "speedup_max": max(ratios),
            "loss_rel_drift": drift[name],
        }
        print(
            f"  {name:>14}: {1000 * result[name]['step_s_median']:.0f} ms a step, baseline / variant "
            f"{result[name]['speedup_median']:.3f} (rounds {min(ratios):.3f}-{max(ratios):.3f}), "
            f"losses within {drift[name]:.1e} of the baseline's",
            flush=True,
        )
    return result


def run_compare(args, batch, mcfg) -> int:
    """``--compare``: print (and with ``--json`` write) the step cost of each variant."""
    variants = VARIANTS if args.compare == "all" else tuple(args.compare.split(","))
    unknown = sorted({part for v in variants for part in v.split("+")} - set(VARIANTS))
    if unknown:
        raise SystemExit(f"train_bench: unknown variants {unknown}; known: {', '.join(VARIANTS)}")
    print(
        f"train_bench --compare: preset {args.preset} {list(mcfg.conv_widths)}, batch {args.batch_size} pairs, "
        f"{mcfg.decode_views or mcfg.K} decoded views, {args.rounds} rounds of {args.steps} steps, torch "
        f"{torch.__version__}, threads {torch.get_num_threads()}/{torch.get_num_interop_threads()}, "
        f"{os.cpu_count()} CPUs",
        flush=True,
    )
    with tempfile.TemporaryDirectory() as tmp:
        result = compare(batch, variants, args.rounds, args.steps, args.batch_size, args.preset, tmp)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"preset": args.preset, "batch_size": args.batch_size, "steps": args.steps, **result}, f, indent=2
            )
    return 0


def run_batch_cpu(args, batch, mcfg, live) -> int:
    """``--batch-cpu``: print (and with ``--json`` write) the CPU time of a batch by part, this code
    against the baseline, and of a training step."""
    print(
        f"train_bench --batch-cpu: preset {args.preset}, batch {args.batch_size} pairs, "
        f"{mcfg.decode_views or mcfg.K} decoded views at {mcfg.image_size} pixels, augment {args.augment or 'off'}, "
        f"backgrounds {live.backgrounds.source if live.backgrounds else 'none'}, {args.rounds} rounds of "
        f"{args.steps} batches, baseline orbitnet/backgrounds.py of {BASELINE[:10]}, {os.cpu_count()} CPUs",
        flush=True,
    )
    result = batch_cpu_by_part(live, args.rounds, args.steps)
    # The step's work on one thread: with two, a busy machine's spinning threads inflate CPU time.
    with tempfile.TemporaryDirectory() as tmp, _settings("threads1"):
        trainer, b = step_trainer("baseline", batch, args.batch_size, args.preset, tmp)
        train_steps(trainer, b, 2, "baseline")  # warm-up
        cpu = time.process_time()
        train_steps(trainer, b, args.steps, "baseline")
        step_ms = 1000 * (time.process_time() - cpu) / args.steps
    print("  CPU ms a batch: " + " ".join(f"{k:>11}" for k in (*PARTS, "total")) + "   bound")
    for name in ("baseline", "current"):
        r = result[name]
        r["shared_core_bound"] = step_ms / (step_ms + r["total"])
        cells = " ".join(f"{r[k]:11.1f}" for k in (*PARTS, "total"))
        print(f"  {name:>14}: {cells}   {r['shared_core_bound']:.3f}")
    print(
        f"  baseline / current: {result['speedup_median']:.3f} a batch (blocks {result['speedup_min']:.3f}-"
        f"{result['speedup_max']:.3f}); same bytes; CPU ms a training step {step_ms:.0f} on one thread "
        f"(bound = step / (step + batch))",
        flush=True,
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"preset": args.preset, "batch_size": args.batch_size, "step_cpu_ms": step_ms, **result}, f, indent=2
            )
    return 0


def main() -> int:
    args = parse_args()
    from orbitnet.data import LiveOrbitData
    from orbitnet.model import OrbitNetConfig
    from orbitnet.train.config import TrainConfig

    mcfg = OrbitNetConfig.preset(args.preset)
    augment = TrainConfig(augment=args.augment).augment_options()  # the same parser and errors as --augment
    live = LiveOrbitData(
        batch_size=args.batch_size,
        K=mcfg.K,
        steps_per_batch=mcfg.decode_views,
        size=mcfg.image_size,
        seed=0,
        augment=augment,
        backgrounds=args.backgrounds,
    )
    # The in-memory batch is one live batch of identical shapes, rendered in a DataLoader worker
    # so that this process starts no GL library before the live run's workers fork.
    from torch.utils.data import DataLoader

    batch = next(
        iter(
            DataLoader(
                LiveOrbitData(
                    batch_size=args.batch_size,
                    K=mcfg.K,
                    steps_per_batch=mcfg.decode_views,
                    size=mcfg.image_size,
                    seed=1,
                ),
                batch_size=None,
                num_workers=1,
            )
        )
    )
    if args.compare:
        return run_compare(args, batch, mcfg)
    if args.batch_cpu:
        return run_batch_cpu(args, batch, mcfg, live)
    with tempfile.TemporaryDirectory() as tmp:
        print(
            f"train_bench: preset {args.preset} {list(mcfg.conv_widths)}, batch {args.batch_size} pairs, "
            f"{mcfg.decode_views or mcfg.K} decoded views, {args.steps} timed steps, torch threads "
            f"{torch.get_num_threads()}, {os.cpu_count()} CPUs",
            flush=True,
        )
        memory, _, cores, step_s = timed_run(
            InMemory(batch), args.steps, args.warmup, args.batch_size, 0, args.preset, os.path.join(tmp, "memory")
        )
        print(f"  memory: {memory:.1f} samples/s, {cores:.2f} cores busy", flush=True)
        live_sps, wait, _, _ = timed_run(
            live, args.steps, args.warmup, args.batch_size, args.workers, args.preset, os.path.join(tmp, "live")
        )
        print(
            f"  live ({args.workers} worker(s)): {live_sps:.1f} samples/s, waiting for data "
            f"{100 * wait:.0f}% of a step",
            flush=True,
        )
    # After the runs: rendering in this process no longer precedes a worker's fork.
    (batch_cpu, parts), step_cpu = batch_cpu_seconds(live), cores * step_s
    bound = step_cpu / (step_cpu + batch_cpu)
    ratio = live_sps / memory
    split = ", ".join(f"{k} {1000 * v:.0f}" for k, v in parts.items())
    print(f"  CPU time: a training step {1000 * step_cpu:.0f} ms, a batch {1000 * batch_cpu:.0f} ms ({split})")
    print(f"  live / memory = {ratio:.3f} (target >= 0.95); bound when the cores are shared: {bound:.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "preset": args.preset,
                    "batch_size": args.batch_size,
                    "steps": args.steps,
                    "workers": args.workers,
                    "memory_samples_per_s": memory,
                    "live_samples_per_s": live_sps,
                    "live_data_wait": wait,
                    "ratio": ratio,
                    "memory_cores_busy": cores,
                    "step_cpu_s": step_cpu,
                    "batch_cpu_s": batch_cpu,
                    "batch_cpu_parts_s": parts,
                    "shared_core_bound": bound,
                    "cpus": os.cpu_count(),
                },
                f,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
