"""Background crops from summed-area tables and compositing on colour planes (orbitnet.backgrounds):
the same bytes as the implementation before them, whatever the tables hold, colour maps included."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch
from PIL import Image

from orbitnet.augment import colour_matrices
from orbitnet.backgrounds import BackgroundPool, composite_batch


def _hash(a) -> str:
    a = a.numpy() if hasattr(a, "numpy") else a
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def _photos(folder, shapes, seed=0):
    """Noise photographs of the given (H, W) (the hardest case for exact sums), as PNG files."""
    rng = np.random.default_rng(seed)
    folder.mkdir(exist_ok=True)
    for k, (h, w) in enumerate(shapes):
        Image.fromarray(rng.integers(0, 256, (h, w, 3), dtype=np.uint8)).save(folder / f"noise{k}.png")
    return folder


def test_crops_are_the_bytes_of_the_implementation_before_the_tables():
    # Recorded with orbitnet/backgrounds.py of commit 1766d43 (torch area and bilinear resizes of
    # each crop): scikit-image's photographs at four sizes, one pool (tables made at 64 pixels).
    pool = BackgroundPool()
    recorded = {
        (48, 64, 0): "6e342d85ac0ee408",
        (40, 32, 1): "f27aa8cda0386ea6",
        (40, 16, 2): "26da00eb70eb3aba",
        (12, 128, 3): "5df08538df5e06a0",
    }
    got = {(n, size, seed): _hash(pool.crops(n, size, np.random.default_rng(seed))) for n, size, seed in recorded}
    assert got == recorded
    assert 0 < pool.table_nbytes <= 256 << 20


@pytest.mark.parametrize("size", [8, 16, 33, 64])
def test_crops_from_tables_equal_crops_from_pixels(tmp_path, size):
    # Odd shapes: thin, prime sides, one over 15 times a 16-pixel crop (sums above 2**16).
    folder = _photos(tmp_path / "photos", [(97, 131), (600, 45), (257, 259), (300, 310), (12, 9)])
    pixels = BackgroundPool(folder, table_bytes=0)
    tables = BackgroundPool(folder)
    some = BackgroundPool(folder, table_bytes=150_000)  # room for a few tables only
    for seed in range(3):
        want = pixels.crops(60, size, np.random.default_rng(seed))
        for pool in (tables, some):
            got = pool.crops(60, size, np.random.default_rng(seed))
            assert got.dtype == np.float32 and got.shape == (60, size, size, 3)
            np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    assert pixels.table_nbytes == 0 and 0 < some.table_nbytes <= 150_000 < tables.table_nbytes


def test_a_photograph_with_a_table_is_still_its_pixels(tmp_path):
    folder = _photos(tmp_path / "photos", [(70, 90)])
    pool = BackgroundPool(folder)
    before = pool.image(0).copy()
    pool.crops(4, 16, np.random.default_rng(0))  # makes its table, drops the decoded image
    assert pool.table_nbytes == 71 * 91 * 3 * 2  # sums modulo 2**16 at 16 pixels
    np.testing.assert_array_equal(pool.image(0), before)


@pytest.mark.parametrize("bad", [-1, True, 2.5, "256"])
def test_table_bytes_must_be_a_non_negative_integer(bad):
    with pytest.raises(ValueError, match=r"backgrounds: table_bytes must be a non-negative integer, got"):
        BackgroundPool(table_bytes=bad)


def _renders(rng, shape):
    """Premultiplied uint8 RGBA with empty, partly and fully covered pixels."""
    alpha = rng.integers(0, 256, shape + (1,), dtype=np.uint8)
    alpha[rng.random(shape) < 0.3] = 0
    alpha[rng.random(shape) < 0.2] = 255
    rgb = rng.integers(0, 256, shape + (3,), dtype=np.uint8)
    return np.concatenate([np.minimum(rgb, alpha), alpha], -1)


def test_composite_is_the_bytes_of_the_implementation_before_the_planes():
    # Recorded with orbitnet/backgrounds.py of commit 1766d43 (float copies of the RGBA batch).
    rng = np.random.default_rng(4)
    alpha = rng.integers(0, 256, (6, 3, 16, 16, 1), dtype=np.uint8)
    rgba = np.concatenate([rng.integers(0, 256, (6, 3, 16, 16, 3), dtype=np.uint8), alpha], -1)
    rgba[..., :3] = np.minimum(rgba[..., :3], alpha)
    gains = rng.uniform(0.8, 1.2, (6, 3)).astype(np.float32)
    bg = (rng.random((6, 16, 16, 3)) * 255).astype(np.float32)
    got = [
        _hash(composite_batch(rgba, 0.0, gains[:, None])),
        _hash(composite_batch(rgba, 0.0)),
        _hash(composite_batch(rgba[:, 0], bg, gains)),
        _hash(composite_batch(rgba[:, 0], 37.5, gains)),
        _hash(composite_batch(rgba[:, 0], bg)),
    ]
    assert got == ["75a2e58a2ad95253", "38d8992d852e4464", "63e3656e475fd94e", "76f1a2657b62c0c8", "4c946bb7c84b3b3a"]


def test_colour_maps_are_the_bytes_of_the_implementation_before_the_planes():
    # Recorded with orbitnet/backgrounds.py of commit 1766d43 (torch's batched 3x3 products).
    rng = np.random.default_rng(6)
    alpha = rng.integers(0, 256, (6, 3, 16, 16, 1), dtype=np.uint8)
    alpha[rng.random(alpha.shape) < 0.3] = 0
    rgba = np.concatenate([rng.integers(0, 256, (6, 3, 16, 16, 3), dtype=np.uint8), alpha], -1)
    rgba[..., :3] = np.minimum(rgba[..., :3], alpha)
    gains = rng.uniform(0.8, 1.2, (6, 3)).astype(np.float32)
    grey, hue, scale = rng.random(6) < 0.3, rng.uniform(-180, 180, 6), rng.uniform(0.5, 1.5, 6)
    m = (colour_matrices(grey, hue) * scale[:, None, None]).astype(np.float32)
    o = np.repeat(rng.uniform(-60, 60, 6)[:, None], 3, 1).astype(np.float32)
    bg = (rng.random((6, 16, 16, 3)) * 255).astype(np.float32)
    got = [
        _hash(composite_batch(rgba[:, 0], bg, gains, m, o)),
        _hash(composite_batch(rgba, 0.0, gains[:, None], m[:, None], o[:, None])),
        _hash(composite_batch(rgba[:, 0], bg, None, m, None)),
        _hash(composite_batch(rgba[:, 0], 0.0, None, None, o)),
    ]
    assert got == ["4d35a688ae2437ab", "a58cba9d141c0fdf", "9fed9e9e3ef8c561", "cc157515da41994f"]


@pytest.mark.parametrize("background", ["photo", 0.0, 100.1, 255.0])
@pytest.mark.parametrize("with_gains", [False, True])
@pytest.mark.parametrize("maps", ["none", "matrix", "offset", "both"])
def test_composite_on_planes_equals_the_torch_path(background, with_gains, maps):
    # Float renders take composite_batch's torch path (float RGBA, torch's 3x3 products); the
    # same levels as uint8 take the planes, which must give the same bytes.
    rng = np.random.default_rng(5)
    rgba = _renders(rng, (5, 2, 12, 10))  # (N, S, H, W, 4), a non-square image
    gains = rng.uniform(0.7, 1.3, (5, 3)).astype(np.float32) if with_gains else None
    bg = (rng.random((5, 12, 10, 3)) * 255).astype(np.float32) if background == "photo" else background
    m = colour_matrices(rng.random(5) < 0.4, rng.uniform(-180, 180, 5)) * rng.uniform(0.5, 1.5, 5)[:, None, None]
    m = m.astype(np.float32) if maps in ("matrix", "both") else None
    o = rng.uniform(-80, 80, (5, 3)).astype(np.float32) if maps in ("offset", "both") else None
    fast = composite_batch(rgba[:, 0], bg, gains, m, o)
    ref = composite_batch(rgba[:, 0].astype(np.float32), bg, gains, m, o)
    assert fast.shape == (5, 3, 12, 10) and fast.is_contiguous() and fast.dtype == ref.dtype == torch.float32
    np.testing.assert_array_equal(fast.numpy().view(np.uint32), ref.numpy().view(np.uint32))
    if not isinstance(bg, np.ndarray):  # targets: every view of an object with its gains and maps
        per_view = [None if a is None else a[:, None] for a in (gains, m, o)]
        fast, ref = composite_batch(rgba, bg, *per_view), composite_batch(rgba.astype(np.float32), bg, *per_view)
        assert fast.shape == (5, 2, 3, 12, 10)
        np.testing.assert_array_equal(fast.numpy().view(np.uint32), ref.numpy().view(np.uint32))
    assert float(fast.min()) >= 0.0 and float(fast.max()) <= 1.0
