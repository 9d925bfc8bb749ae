"""The live data's mesh pool: least-recently-used eviction under a count and a byte budget."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from orbitnet import meshes
from orbitnet.data import LiveOrbitData
from orbitnet.mesh_pool import MeshPool, resident_bytes
from orbitnet.render import Renderer

from conftest import TORCS_CARS


@pytest.fixture
def r():
    return Renderer(size=32)


def _pool(r, sources, max_bytes=None, capacity=100):
    return MeshPool(r, sources, capacity, "auto", "auto", max_bytes=max_bytes)


def _sizes(sources):
    """Bytes each source takes in a renderer, measured by a pool without limits."""
    pool = _pool(Renderer(size=32), sources)
    for i in range(len(sources)):
        pool.get(i)
    return [pool.sizes[i] for i in range(len(sources))]


@pytest.fixture(scope="module")
def cars():
    """Procedural cars of different sizes (plus a textured quad: texture layers count too)."""
    return [meshes.procedural_car(s) for s in range(5)] + [meshes.textured_quad(), meshes.sphere()]


def test_a_mesh_counts_its_vertices_indices_materials_and_texture_layers(r):
    quad = meshes.textured_quad()
    before = r.stats()
    r.add(quad)
    after = r.stats()
    layer = sum((256 >> level) ** 2 * 4 for level in range(9))
    assert after["texture_layers"] - before["texture_layers"] == 1
    want = (
        (after["vertices"] - before["vertices"]) * 40
        + (after["indices"] - before["indices"]) * 4
        + (after["materials"] - before["materials"]) * 32
        + layer
    )
    assert resident_bytes(after) - resident_bytes(before) == want
    assert resident_bytes(after, capacity=True) >= resident_bytes(after)


def test_eviction_is_least_recently_used(r, cars):
    budget = sum(_sizes(cars[:4])) - 1  # any three of the four cars fit, not all four
    unloaded = []
    pool = _pool(r, cars[:4], max_bytes=budget)
    real_unload = r.unload
    r.unload = lambda ref: (unloaded.append(ref.name), real_unload(ref))
    for i in (0, 1, 2, 0):  # 1 is now the least recently used
        pool.get(i)
    assert unloaded == []
    pool.get(3)
    assert unloaded == [cars[1].name] and list(pool.resident) == [2, 0, 3]
    pool.get(1)  # 2 is the least recently used now
    assert unloaded == [cars[1].name, cars[2].name] and list(pool.resident) == [0, 3, 1]
    assert pool.evictions == 2 and pool.loads == 5


def test_the_budget_holds_after_every_load(r, cars):
    sizes = _sizes(cars)
    budget = sorted(sizes)[-1] + sorted(sizes)[-2]
    pool = _pool(r, cars, max_bytes=budget)
    rng = np.random.default_rng(0)
    for i in rng.integers(len(cars), size=200):
        assert pool.get(int(i)) is not None
        used = resident_bytes(r.stats())
        assert used == pool.bytes <= budget
        assert int(i) in pool.resident
    assert pool.evictions > 20 and r.stats()["meshes"] == len(pool.resident)


def test_the_count_limit_still_applies(r, cars):
    pool = _pool(r, cars, capacity=2)
    for i in (0, 1, 2, 1, 3):
        pool.get(i)
    assert list(pool.resident) == [1, 3] and r.stats()["meshes"] == 2


def test_an_evicted_mesh_reloads_and_renders_the_same_bytes(r, torcs_dir):
    files = [torcs_dir / c / f"{c}.acc" for c in TORCS_CARS]
    sizes = _sizes(files)
    pool = _pool(r, files, max_bytes=max(sizes))  # one at a time
    first = r.render_orbits([pool.get(3)], azimuths=[0.0, 90.0], elevations=[20.0])
    pool.get(0)
    assert 3 not in pool.resident and pool.evictions == 1
    again = r.render_orbits([pool.get(3)], azimuths=[0.0, 90.0], elevations=[20.0])
    assert pool.loads == 3 and (first[..., 3] > 0).mean() > 0.05
    assert np.array_equal(first, again)


def test_a_mesh_larger_than_the_budget_is_refused_by_name(r, torcs_dir):
    car = torcs_dir / "car1-trb1" / "car1-trb1.acc"
    pool = _pool(r, [car], max_bytes=100_000)
    with pytest.raises(
        ValueError,
        match=r"mesh .*car1-trb1\.acc takes 0\.5 MiB in the renderer, more than the mesh memory budget of 0\.1 MiB",
    ):
        pool.get(0)
    assert r.stats()["meshes"] == 0


def test_a_batch_whose_meshes_do_not_fit_together_is_refused(r, cars):
    sizes = _sizes(cars[:3])
    pool = _pool(r, cars[:3], max_bytes=max(sizes) + min(sizes) // 2)
    pool.start_batch()
    pool.get(0)
    with pytest.raises(ValueError, match=r"the 2 meshes one batch draws \(car_0, car_1\) take .* MiB together"):
        pool.get(1)
    pool.start_batch()  # the next batch may evict the first one's meshes
    assert pool.get(1) is not None and list(pool.resident) == [1]


@pytest.mark.parametrize("bad", [0, -5, 1.5, True, "64"])
def test_bad_budgets(bad):
    with pytest.raises(ValueError, match="mesh_memory must be a positive number of MiB or None"):
        LiveOrbitData(procedural=2, batch_size=2, mesh_memory=bad)


def test_the_stream_does_not_depend_on_the_budget(torcs_dir):
    """1 MiB holds two of the four textured cars: batches evict and reload, same pixels."""
    files = [torcs_dir / c / f"{c}.acc" for c in TORCS_CARS]
    options = dict(batch_size=2, K=12, steps_per_batch=2, size=32, meshes=files, seed=3, backgrounds=None)
    tight = LiveOrbitData(mesh_memory=1, **options)
    free = LiveOrbitData(**options)
    for g in range(8):
        a, b = tight.make_batch(g), free.make_batch(g)
        assert torch.equal(a.x1, b.x1) and torch.equal(a.x2, b.x2)
        assert torch.equal(a.target1, b.target1) and torch.equal(a.target2, b.target2)
        assert tight._cache.stats()["bytes"] <= 2**20
    assert tight._cache.evictions > 0 and free._cache.evictions == 0
    assert tight._cache.loads > free._cache.loads == len(free._cache.resident)
