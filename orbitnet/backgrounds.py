"""Real photographs behind the renders (paper section 3.4): the background pool and compositing.

:class:`BackgroundPool` draws random crops of photographs (any folder of images, or the photographs
bundled with scikit-image); :func:`composite_batch` puts premultiplied RGBA renders over them (or
over black) as the float tensors the network reads. Training composites the *inputs only*
(:mod:`orbitnet.data`); the evaluation composites its test views the same way, and the synthetic
reference (:mod:`orbitnet.reference`) is a render on black. :mod:`orbitnet.data` re-exports both names.

Both run on the CPU for every live batch, so they are written to cost little without changing a
byte of what they return: a crop shrunk to the output size is the exact area average of
``F.interpolate(mode="area")``, read from a summed-area table of its photograph (four look-ups an
output pixel whatever the crop's size), and compositing is a few in-place numpy passes over
uint8 and float32 colour planes.
"""

from __future__ import annotations

import os
import warnings
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .constants import IMAGE_SUFFIXES, SKIMAGE_PHOTOS
from .io import read_rgb

__all__ = ["BackgroundPool", "TABLE_BYTES", "composite_batch"]

#: Default memory of a pool's summed-area tables: 2 bytes a pixel and channel for photographs up
#: to about 15 times the crop size (4 above), so about 25 MB for scikit-image's 13 photographs and
#: 65 MB for the 24 of ``orbitnet data train-backgrounds`` at 64 pixels.
TABLE_BYTES = 256 << 20

_F1, _F255 = np.float32(1.0), np.float32(255.0)


class BackgroundPool:
    """Real photographs to crop backgrounds from.

    Parameters
    ----------
    directory : str or PathLike, optional
        Any folder of images, searched recursively (SUN2012's layout works as it is). Default:
        the photographs bundled with scikit-image.
    cache : int
        Decoded images kept in memory (the folder may hold many thousands).
    table_bytes : int
        Memory for summed-area tables of photographs (:data:`TABLE_BYTES` by default), from
        which crops are shrunk at a cost that does not grow with the crop. A photograph gets one
        when it is first cropped while there is room (its decoded image is then dropped, the
        table holds the pixels too); the others are cropped from their pixels, more slowly. The
        crops are the same either way; 0 turns the tables off.

    Raises
    ------
    ValueError
        When the folder does not exist or holds no image file, or ``table_bytes`` is not a
        non-negative integer. Files that cannot be decoded are found as they are drawn, and
        skipped with a warning.
    """

    def __init__(self, directory: str | os.PathLike | None = None, cache: int = 256, table_bytes: int = TABLE_BYTES):
        if isinstance(table_bytes, bool) or not isinstance(table_bytes, (int, np.integer)) or table_bytes < 0:
            raise ValueError(f"backgrounds: table_bytes must be a non-negative integer, got {table_bytes!r}")
        if directory is None:
            import skimage

            root = Path(skimage.__file__).parent / "data"
            self.paths = [root / name for name in SKIMAGE_PHOTOS if (root / name).is_file()]
            self.source = "scikit-image photographs"
        else:
            root = Path(directory)
            if not root.is_dir():
                raise ValueError(f"backgrounds: {root} is not a directory")
            self.paths = sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
            self.source = str(root)
        if not self.paths:
            raise ValueError(f"backgrounds: no images found in {self.source}")
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache
        self._bad: set[int] = set()  # files found unreadable
        self._tables: dict[int, np.ndarray] = {}  # summed-area tables, uint16 or uint32 (H + 1, W + 1, 3)
        self._table_room = int(table_bytes)

    def __len__(self) -> int:
        return len(self.paths)

    @property
    def table_nbytes(self) -> int:
        """Bytes of the summed-area tables this pool holds (at most its ``table_bytes``)."""
        return sum(t.nbytes for t in self._tables.values())

    def image(self, i: int) -> np.ndarray:
        """Photograph ``i`` as uint8 (H, W, 3).

        Raises ``ValueError`` naming the file when it cannot be read (:meth:`crops` skips such
        files instead)."""
        if i in self._tables:
            table = self._tables[i]
            return _pixels(table, 0, 0, table.shape[0] - 1, table.shape[1] - 1)
        if i in self._cache:
            self._cache.move_to_end(i)
            return self._cache[i]
        try:
            img = read_rgb(self.paths[i])
        except ValueError as e:  # an unreadable file in a user folder
            raise ValueError(f"backgrounds: {e}") from None
        self._cache[i] = img
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return img

    def _readable(self, rng: np.random.Generator) -> tuple[int, tuple[int, int]]:
        """A random photograph and its (H, W); an unreadable one is skipped with a warning (one
        bad file among thousands must not stop a run hours in), and another one drawn.

        A bad file costs one more draw whether it is found now or was found before, so the
        draws do not depend on what this process (one DataLoader worker of several, or a resumed
        run) has read so far."""
        while len(self._bad) < len(self.paths):
            i = int(rng.integers(len(self.paths)))
            if i in self._bad:
                continue
            if i in self._tables:
                return i, (self._tables[i].shape[0] - 1, self._tables[i].shape[1] - 1)
            try:
                return i, self.image(i).shape[:2]
            except ValueError as e:
                self._bad.add(i)
                warnings.warn(
                    f"{e}; skipped ({len(self.paths) - len(self._bad)} photographs left)", RuntimeWarning, stacklevel=3
                )
        raise ValueError(f"backgrounds: no readable image in {self.source}")

    def _table(self, i: int, size: int) -> np.ndarray | None:
        """The summed-area table of photograph ``i``, made now if there is room; None if not.

        Its sums are modulo 2**16 where a bin of a crop to ``size`` holds less than that (crops
        up to about 15 times ``size``), else modulo 2**32."""
        if i not in self._tables:
            img = self.image(i)
            h, w = img.shape[:2]
            dtype = np.uint16 if (-(-min(h, w) // size) + 1) ** 2 * 255 < 2**16 else np.uint32
            need = (h + 1) * (w + 1) * 3 * np.dtype(dtype).itemsize
            if need > self._table_room:
                return None
            self._tables[i] = _summed_area(img, dtype)
            self._table_room -= need
            self._cache.pop(i, None)  # the table holds the pixels too
        return self._tables[i]

    def _crop_pixels(self, i: int, y: int, x: int, c: int) -> np.ndarray:
        """uint8 (c, c, 3): the square of side ``c`` at row ``y``, column ``x`` of photograph ``i``."""
        if i in self._tables:
            return _pixels(self._tables[i], y, x, c, c)
        return self.image(i)[y : y + c, x : x + c]

    def crops(self, n: int, size: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` random crops (random photo, scale, position, mirror) resized to size x size.

        A crop at least ``size`` wide is area-averaged (``F.interpolate(mode="area")``), a smaller
        one bilinearly enlarged. Unreadable photographs are skipped with a warning (``ValueError``
        once none is left).

        Returns
        -------
        ndarray, float32, (n, size, size, 3) in [0, 255]
        """
        out = np.empty((n, size, size, 3), np.float32)
        tabled, sums, heights, widths = [], [], [], []  # crops shrunk from a summed-area table
        for j in range(n):
            i, (h, w) = self._readable(rng)
            side = min(h, w)
            c = int(rng.integers(min(side, max(8, min(side, size) // 2)), side + 1))
            y, x = int(rng.integers(h - c + 1)), int(rng.integers(w - c + 1))
            mirror = rng.random() < 0.5
            start, stop = _area_bins(c, size)
            table = self._table(i, size) if c >= size else None
            if table is None or not _sums_exact(stop - start, table.dtype):  # enlarged, or no table: pixels
                crop = _resized(self._crop_pixels(i, y, x, c), size)
                out[j] = crop[:, ::-1] if mirror else crop
                continue
            left, right = (start[::-1], stop[::-1]) if mirror else (start, stop)  # mirrored: columns reversed
            rows, cols = y + np.concatenate([start, stop]), x + np.concatenate([left, right])
            corners = np.take(table.reshape(-1, 3), rows[:, None] * table.shape[1] + cols, axis=0)
            s = size  # corners (2 size, 2 size, 3): start and stop rows x left and right columns
            sums.append(corners[s:, s:] - corners[:s, s:] - corners[s:, :s] + corners[:s, :s])
            tabled.append(j)
            heights.append(stop - start)
            widths.append(right - left)
        if tabled:
            # As adaptive_avg_pool2d: an exact integer sum, divided by the bin's height, then its width.
            area = np.stack(sums).astype(np.float32)  # (T, size, size, 3)
            area /= np.stack(heights).astype(np.float32)[:, :, None, None]
            area /= np.stack(widths).astype(np.float32)[:, None, :, None]
            out[tabled] = area
        return out


def _summed_area(img: np.ndarray, dtype=np.uint32) -> np.ndarray:
    """(H + 1, W + 1, 3) of unsigned ``dtype``: the sum of ``img[:y, :x]`` at ``[y, x]``, modulo
    the dtype's range, which keeps the sum of any rectangle below that range exact."""
    h, w, _ = img.shape
    table = np.zeros((h + 1, w + 1, 3), dtype)
    np.cumsum(img, axis=0, dtype=dtype, out=table[1:, 1:])
    np.cumsum(table[1:, 1:], axis=1, out=table[1:, 1:])
    return table


def _pixels(table: np.ndarray, y: int, x: int, h: int, w: int) -> np.ndarray:
    """The uint8 pixels ``[y : y + h, x : x + w]`` of a photograph, from its summed-area table."""
    t = table[y : y + h + 1, x : x + w + 1]
    return (t[1:, 1:] - t[:-1, 1:] - t[1:, :-1] + t[:-1, :-1]).astype(np.uint8)


def _area_bins(c: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The input rows of each output row of an area resize from ``c`` to ``size``:
    ``[start, stop)``, as adaptive average pooling takes them."""
    o = np.arange(size)
    return (o * c) // size, ((o + 1) * c + size - 1) // size


def _sums_exact(bins: np.ndarray, dtype) -> bool:
    """Whether the sums of a bin's levels are exact in a table of ``dtype`` and as float32 sums
    (in any order, as adaptive average pooling adds them)."""
    return int(bins.max()) ** 2 * 255 < min(2**24, 2 ** (8 * np.dtype(dtype).itemsize))


def _resized(pixels: np.ndarray, size: int) -> np.ndarray:
    """uint8 (c, c, 3) pixels resized to float32 (size, size, 3): area average when shrinking,
    bilinear when enlarging."""
    c = pixels.shape[0]
    crop = torch.from_numpy(np.ascontiguousarray(pixels)).permute(2, 0, 1)[None].float()
    crop = F.interpolate(
        crop,
        size=(size, size),
        mode="area" if c >= size else "bilinear",
        **({} if c >= size else {"align_corners": False}),
    )
    return crop[0].permute(1, 2, 0).numpy()


def composite_batch(
    rgba: np.ndarray,
    background: np.ndarray | float,
    gains: np.ndarray | None = None,
    matrix: np.ndarray | None = None,
    offset: np.ndarray | None = None,
) -> torch.Tensor:
    """Premultiplied RGBA renders over backgrounds, as float CHW tensors in [0, 1].

    Parameters
    ----------
    rgba : ndarray, uint8, (N, ..., H, W, 4)
    background : ndarray float (N, H, W, 3) in [0, 255], or a scalar
    gains : ndarray float (N, ..., 3), optional
        Per-object RGB gains (colour jitter), applied before compositing; colour stays
        premultiplied (never above coverage).
    matrix : ndarray float (N, ..., 3, 3), optional
        Per-object colour map applied after the gains (``rgb <- matrix @ rgb``; appearance
        augmentation, :mod:`orbitnet.augment`); exact on premultiplied colour.
    offset : ndarray float (N, ..., 3), optional
        Per-object colour offset in levels at full coverage (added times coverage), after ``matrix``.

    Returns
    -------
    Tensor, float32, (N, ..., 3, H, W)
    """
    float32 = not isinstance(background, np.ndarray) or background.dtype == np.float32
    if rgba.dtype == np.uint8 and float32:
        return _composite_planes(rgba, background, gains, matrix, offset)
    t = torch.from_numpy(rgba).float()
    rgb, alpha = t[..., :3], t[..., 3:]
    if gains is not None:
        g = torch.from_numpy(np.ascontiguousarray(gains, dtype=np.float32))
        rgb = torch.minimum(rgb * g.reshape(g.shape[:-1] + (1,) * 2 + (3,)), alpha)
    if matrix is not None or offset is not None:
        if matrix is not None:
            m = torch.from_numpy(np.ascontiguousarray(matrix, dtype=np.float32))
            rgb = (m.reshape(m.shape[:-2] + (1, 1, 3, 3)) @ rgb[..., None])[..., 0]
        if offset is not None:
            o = torch.from_numpy(np.ascontiguousarray(offset, dtype=np.float32))
            rgb = rgb + o.reshape(o.shape[:-1] + (1, 1, 3)) * (alpha / 255.0)
        rgb = torch.minimum(rgb.clamp(min=0.0), alpha)
    if isinstance(background, np.ndarray):
        bg = torch.from_numpy(background)
        bg = bg.reshape(bg.shape[:1] + (1,) * (rgb.dim() - 4) + bg.shape[1:])
        rgb = rgb + (1.0 - alpha / 255.0) * bg
    elif background:
        rgb = rgb + (1.0 - alpha / 255.0) * float(background)
    return (rgb / 255.0).clamp_(0.0, 1.0).movedim(-1, -3).contiguous()


def _composite_planes(rgba: np.ndarray, background, gains, matrix, offset) -> torch.Tensor:
    """:func:`composite_batch` of uint8 renders: the same float32 operations, one after the other
    on whole colour planes, in place, from uint8 planes (no float copy of the RGBA batch)."""
    planes = np.ascontiguousarray(np.moveaxis(rgba, -1, -3))  # uint8 (N, ..., 4, H, W)
    rgb, alpha = planes[..., :3, :, :], planes[..., 3:, :, :]
    out = np.empty(rgb.shape, np.float32)
    if gains is None:
        np.copyto(out, rgb)
    else:
        g = np.asarray(gains, np.float32)
        np.multiply(rgb, g.reshape(g.shape + (1, 1)), out=out)
        np.minimum(out, alpha, out=out)
    if matrix is not None or offset is not None:
        out = _colour_map(out, alpha, matrix, offset)
    if isinstance(background, np.ndarray) or background:
        uncovered = np.subtract(_F1, np.divide(alpha, _F255, dtype=np.float32), dtype=np.float32)
        if isinstance(background, np.ndarray):
            bg = background.reshape(background.shape[:1] + (1,) * (out.ndim - 4) + background.shape[1:])
            out += uncovered * np.moveaxis(bg, -1, -3)
        else:
            out += uncovered * np.float32(background)
    np.divide(out, _F255, out=out)
    np.clip(out, 0.0, 1.0, out=out)
    return torch.from_numpy(out)


def _colour_map(rgb: np.ndarray, alpha: np.ndarray, matrix, offset) -> np.ndarray:
    """Colour planes (N, ..., 3, H, W) through per-object maps as the torch path computes them:
    each channel the sum ``((0 + m0 r) + m1 g) + m2 b`` in that order (torch's batched product of
    3x3 by 3x1), plus ``offset`` times coverage, then within [0, coverage]."""
    if matrix is not None:
        m = np.asarray(matrix, np.float32)
        m = m.reshape(m.shape + (1, 1))  # (N, ..., 3, 3, 1, 1)
        mapped, term = np.empty_like(rgb), np.empty_like(rgb[..., 0, :, :])
        for i in range(3):
            acc = mapped[..., i, :, :]
            np.multiply(m[..., i, 0, :, :], rgb[..., 0, :, :], out=acc)
            np.add(acc, np.float32(0.0), out=acc)  # -0 is +0, as torch's sum from 0
            for k in (1, 2):
                acc += np.multiply(m[..., i, k, :, :], rgb[..., k, :, :], out=term)
        rgb = mapped
    if offset is not None:
        o = np.asarray(offset, np.float32)
        rgb += o.reshape(o.shape + (1, 1)) * np.divide(alpha, _F255, dtype=np.float32)
    np.maximum(rgb, np.float32(0.0), out=rgb)
    np.minimum(rgb, alpha, out=rgb)
    return rgb
