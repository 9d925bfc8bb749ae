"""Geometric augmentation of live training data (orbitnet.geometry_aug through LiveOrbitData):
variants drawn from the seed, the pool indices, a reproducible stream, and the default untouched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from orbitnet import meshes
from orbitnet.geometry_aug import MAX_STRETCH, STRETCHES, GeometryAug, MeshVariant

from _plain_car import plain_car_data

LABELS = ("theta1", "theta2", "elevation", "steps", "pose_diff")


def test_variants_are_drawn_from_the_seed_within_the_strength():
    geo = GeometryAug(deform=0.6, mirror=0.5, variants=5)
    d = geo.deformation(seed=3, mesh=2, variant=1, mirrored=False)
    assert d == geo.deformation(3, 2, 1, False)  # the same in every process and session
    assert d != geo.deformation(4, 2, 1, False) and d != geo.deformation(3, 1, 1, False)
    values = np.array(
        [[getattr(geo.deformation(0, m, j, False), s) for s in STRETCHES] for m in range(8) for j in (1, 2)]
    )
    assert np.all(np.abs(values) <= 0.6 * MAX_STRETCH) and np.abs(values).max() > 0.25
    zero = geo.deformation(3, 2, 0, True)  # variant 0 is the car as it is
    assert all(getattr(zero, s) == 0 for s in STRETCHES) and zero.mirror


def test_the_pool_holds_every_variant_that_can_be_drawn():
    real = [Path("a.obj"), meshes.procedural_car(1)]
    sources = real + ["proc0", "proc1", "proc2"]
    renderer = object()
    assert GeometryAug().pool(renderer, sources, 2, 0, "auto", "auto") == (renderer, sources)  # off: as it is
    for geo, per_mesh in (
        (GeometryAug(deform=0.5, variants=3), 3),
        (GeometryAug(mirror=0.3), 2),
        (GeometryAug(0.5, 0.3, 3), 6),
    ):
        view, pooled = geo.pool(renderer, sources, 2, 0, "+y", "+x")
        assert view.renderer is renderer and len(pooled) == 2 * per_mesh + 3 and pooled[-3:] == sources[2:]
        assert pooled[0] is real[0] and pooled[per_mesh] is real[1]  # variant 0, unmirrored: the mesh itself
        assert all(isinstance(p, MeshVariant) for p in pooled[1:per_mesh] + pooled[per_mesh + 1 : 2 * per_mesh])
        rng = np.random.default_rng(0)
        picked = {geo.pick(i, rng, 2) for i in (0, 1) for _ in range(400)}
        assert picked == set(range(2 * per_mesh))  # every slot reachable (so "every mesh failed" can be told)
        assert geo.pick(3, rng, 2) == 2 * per_mesh + 1  # a procedural car: its own index, shifted
    # Always mirrored: only mirrored variants, none of the originals.
    _, pooled = GeometryAug(mirror=1.0).pool(renderer, sources, 2, 0, "+y", "+x")
    assert [p.name for p in pooled[:2]] == ["a.obj (mirrored)", "car_1 (mirrored)"]
    assert all(p.deformation.mirror for p in pooled[:2])


def test_picks_draw_nothing_when_off_and_only_for_real_meshes():
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    assert [GeometryAug().pick(i, rng, 2) for i in range(5)] == list(range(5))
    assert GeometryAug(deform=0.5, mirror=0.5).pick(4, rng, 2) == 2 * 8 + 2
    assert rng.bit_generator.state == before


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(deform=1.5), r"deform must be within \[0, 1\], got 1.5"),
        (dict(deform=float("nan")), r"deform must be within \[0, 1\], got nan"),
        (dict(mirror=-0.1), r"mirror must be within \[0, 1\], got -0.1"),
        (dict(mirror="half"), r"mirror must be a number within \[0, 1\], got 'half'"),
        (dict(variants=0), "deform_variants must be a positive integer, got 0"),
        (dict(variants=2.5), "deform_variants must be a positive integer, got 2.5"),
        (dict(deform=0.5, variants=1), "deform_variants must be at least 2 with deform > 0"),
    ],
)
def test_bad_options_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        GeometryAug(**kw)
    live = {("deform_variants" if k == "variants" else k): v for k, v in kw.items()}
    with pytest.raises(ValueError, match=match):
        plain_car_data(**live)


def _equal(a, b) -> bool:
    return all(torch.equal(getattr(a, n), getattr(b, n)) for n in ("x1", "x2", "target1", "target2", *LABELS))


def test_off_is_the_stream_without_it():
    a, b = plain_car_data(batch_size=4, seed=2), plain_car_data(batch_size=4, seed=2, deform=0.0, mirror=0.0)
    assert not b.geometry.active and _equal(a.make_batch(3), b.make_batch(3))


def test_deformed_and_mirrored_streams_are_reproducible_and_keep_their_labels():
    kw = dict(batch_size=6, seed=1, deform=0.8, mirror=0.5, deform_variants=3)
    a, b = plain_car_data(**kw), plain_car_data(**kw)
    first = a.make_batch(2)
    assert _equal(first, b.make_batch(2))  # a second process draws the same shapes and pairs
    b.skip_to(5)
    assert _equal(next(iter(b)), a.make_batch(5))  # and resumes exactly
    plain = plain_car_data(batch_size=6, seed=1).make_batch(2)
    assert torch.equal(first.steps, plain.steps)
    assert not torch.equal(first.x1, plain.x1)  # the car changed shape or side
    pool = a._cache
    assert len(pool.sources) == 3 * 2 and isinstance(pool.sources[1], MeshVariant)
    assert len(pool.resident) > 1  # pairs used more than the car as it is


def _lopsided_car() -> meshes.Mesh:
    """A procedural car with a box stuck to its left side: its mirror image looks different."""
    car, box = meshes.procedural_car(5), meshes.cube()
    fin = box.vertices * np.array([0.6, 0.4, 0.3], np.float32) + np.array([0.3, 0.5, 0.3], np.float32)
    return meshes.Mesh(
        vertices=np.concatenate([car.vertices, fin]),
        faces=np.concatenate([car.faces, box.faces + len(car.vertices)]),
        colors=np.concatenate([car.colors, np.tile([30, 220, 30, 255], (len(fin), 1))]).astype(np.uint8),
        name="lopsided car",
    )


def test_procedural_cars_are_left_as_they_are():
    # A mesh and procedural cars: the procedural pairs are the pairs of the stream without it.
    kw = dict(batch_size=8, seed=4, meshes=[_lopsided_car()], procedural=3, mesh_share=0.3)
    plain = plain_car_data(**kw)
    geo = plain_car_data(**kw, mirror=1.0)  # always mirrored: no draw, the same pairs
    a, b = plain.make_batch(1), geo.make_batch(1)
    assert all(torch.equal(getattr(a, n), getattr(b, n)) for n in LABELS)
    same = [torch.equal(a.x1[i], b.x1[i]) for i in range(8)]
    assert any(same) and not all(same)  # procedural pairs unchanged, the mesh's mirrored
