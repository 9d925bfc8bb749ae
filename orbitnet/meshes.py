"""Built-in meshes as numpy arrays: test solids, a textured quad and procedural cars.

They need no download, so tests, the demo and live training can run anywhere. All of them
follow the project conventions (the README's *Conventions*): a right-handed world with
**z up**; a car in its canonical pose has its **front towards +x** and its **left side
towards +y**. Faces are
counter-clockwise seen from outside (outward normals by the right-hand rule), texture
coordinates have v up ((0, 0) is the bottom-left of the texture, as in OpenGL and OBJ) and
texture images have row 0 at the top.

Procedural cars are in metres with the ground at z = 0 and the body centred on x = y = 0; the
renderer's normalisation (bounding-box centre, unit bounding sphere) applies to them as to any
imported mesh.

Writers (`Mesh.save_obj`, `Mesh.save_ply`, `Mesh.save_gltf`) produce small files for the
assimp importer's tests.
"""

from __future__ import annotations

import base64
import colorsys
import dataclasses
import json
import os
import struct
import zlib
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = [
    "Mesh",
    "CarParams",
    "cube",
    "tetrahedron",
    "textured_quad",
    "sphere",
    "car_params",
    "procedural_car",
    "procedural_cars",
    "encode_png",
    "builtin_mesh",
    "BUILTIN",
    "CUBE_FACE_COLORS",
    "QUAD_TEXTURE_COLORS",
    "HEADLIGHT_COLOR",
    "TAILLIGHT_COLOR",
    "GLASS_COLOR",
    "TYRE_COLOR",
    "RIM_COLOR",
    "GRILLE_COLOR",
    "PLATE_COLOR",
    "UNDERBODY_COLOR",
    "EXHAUST_COLOR",
    "SPOILER_COLOR",
]

PathLike = Union[str, "os.PathLike[str]"]
Seed = Union[int, np.integer, np.random.Generator]

# --------------------------------------------------------------------------------------------
# Colours (RGBA uint8). Lights, glass and tyres use these exact values so tests can find them.
# --------------------------------------------------------------------------------------------

HEADLIGHT_COLOR = (255, 246, 204, 255)
TAILLIGHT_COLOR = (196, 18, 24, 255)
GLASS_COLOR = (34, 46, 62, 255)
TYRE_COLOR = (24, 24, 26, 255)
RIM_COLOR = (172, 174, 180, 255)
GRILLE_COLOR = (32, 32, 34, 255)
PLATE_COLOR = (236, 236, 230, 255)
UNDERBODY_COLOR = (40, 40, 42, 255)
EXHAUST_COLOR = (96, 96, 102, 255)
SPOILER_COLOR = (28, 28, 30, 255)
_RESERVED_COLORS = {
    HEADLIGHT_COLOR, TAILLIGHT_COLOR, GLASS_COLOR, TYRE_COLOR, RIM_COLOR, GRILLE_COLOR,
    PLATE_COLOR, UNDERBODY_COLOR, EXHAUST_COLOR, SPOILER_COLOR,
}

#: Face colours of `cube`, in the order +x, -x, +y, -y, +z, -z.
CUBE_FACE_COLORS = (
    (220, 40, 40, 255),   # +x red
    (40, 200, 200, 255),  # -x cyan
    (40, 180, 60, 255),   # +y green
    (200, 40, 200, 255),  # -y magenta
    (40, 70, 220, 255),   # +z blue
    (230, 210, 40, 255),  # -z yellow
)

#: Quadrant colours (RGB) of the default `textured_quad` texture as seen from +x:
#: top-left, top-right, bottom-left, bottom-right.
QUAD_TEXTURE_COLORS = (
    (255, 0, 0),    # top-left red
    (0, 255, 0),    # top-right green
    (0, 0, 255),    # bottom-left blue
    (255, 255, 0),  # bottom-right yellow
)


# --------------------------------------------------------------------------------------------
# Mesh
# --------------------------------------------------------------------------------------------


def _as_uint8(name: str, a) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must be uint8 (0-255), got dtype {a.dtype}")
    if a.size and (a.min() < 0 or a.max() > 255):
        raise ValueError(f"{name} must be within [0, 255], got [{a.min()}, {a.max()}]")
    return a.astype(np.uint8)


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Mesh:
    """A triangle mesh held in numpy arrays.

    The constructor converts and checks its arguments; the arrays should be treated as
    read-only (a new mesh is cheap: ``dataclasses.replace(mesh, texture=...)``).

    Parameters
    ----------
    vertices : array_like, (V, 3)
        Vertex positions, stored as float32; finite. z is up.
    faces : array_like of int, (F, 3)
        Vertex indices of each triangle, stored as int32, counter-clockwise seen from
        outside. ``F >= 1``.
    colors : array_like of uint8, (V, 4) or (V, 3), optional
        Per-vertex RGBA colours (alpha 255 is added to RGB). Flat-coloured faces have their
        own vertices.
    uvs : array_like, (V, 2), optional
        Per-vertex texture coordinates, stored as float32, v up: (0, 0) is the bottom-left
        of the texture.
    texture : array_like of uint8, (H, W, 3) or (H, W, 4), optional
        Texture image, row 0 at the top. Needs ``uvs``.
    name : str
        A name for logs, caches and file contents.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: Optional[np.ndarray] = None
    uvs: Optional[np.ndarray] = None
    texture: Optional[np.ndarray] = None
    name: str = "mesh"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        v = np.ascontiguousarray(self.vertices, dtype=np.float32)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
            raise ValueError(f"vertices must have shape (V, 3) with V >= 3, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices must be finite (no NaN or inf)")
        f = np.asarray(self.faces)
        if not np.issubdtype(f.dtype, np.integer):
            raise ValueError(f"faces must be integer vertex indices, got dtype {f.dtype}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
            raise ValueError(f"faces must have shape (F, 3) with F >= 1, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(
                f"faces must index vertices in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]"
            )
        set_(self, "vertices", v)
        set_(self, "faces", np.ascontiguousarray(f, dtype=np.int32))
        if self.colors is not None:
            c = _as_uint8("colors", self.colors)
            if c.ndim != 2 or c.shape != (len(v), c.shape[1]) or c.shape[1] not in (3, 4):
                raise ValueError(f"colors must have shape ({len(v)}, 4) or ({len(v)}, 3), got {c.shape}")
            if c.shape[1] == 3:
                c = np.concatenate([c, np.full((len(c), 1), 255, np.uint8)], axis=1)
            set_(self, "colors", c)
        if self.uvs is not None:
            uv = np.ascontiguousarray(self.uvs, dtype=np.float32)
            if uv.shape != (len(v), 2):
                raise ValueError(f"uvs must have shape ({len(v)}, 2), got {uv.shape}")
            if not np.all(np.isfinite(uv)):
                raise ValueError("uvs must be finite (no NaN or inf)")
            set_(self, "uvs", uv)
        if self.texture is not None:
            t = _as_uint8("texture", self.texture)
            if t.ndim != 3 or t.shape[2] not in (3, 4) or t.shape[0] < 1 or t.shape[1] < 1:
                raise ValueError(f"texture must have shape (H, W, 3) or (H, W, 4), got {t.shape}")
            if self.uvs is None:
                raise ValueError("a texture needs uvs (texture coordinates), got uvs=None")
            set_(self, "texture", t)
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a str, got {type(self.name).__name__}")

    def __repr__(self) -> str:
        extras = [k for k in ("colors", "uvs") if getattr(self, k) is not None]
        if self.texture is not None:
            extras.append("texture=%dx%dx%d" % self.texture.shape)
        more = ", " + ", ".join(extras) if extras else ""
        return f"Mesh({self.name!r}, V={self.n_vertices}, F={self.n_faces}{more})"

    # ---- geometry ---------------------------------------------------------------------------

    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        """Number of triangles F."""
        return len(self.faces)

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box.

        Returns
        -------
        numpy.ndarray of float32, (2, 3)
            Row 0 the minimum corner, row 1 the maximum corner.
        """
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def _corners(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = self.vertices.astype(np.float64)
        return v[self.faces[:, 0]], v[self.faces[:, 1]], v[self.faces[:, 2]]

    def face_normals(self) -> np.ndarray:
        """Unnormalised face normals (b - a) x (c - a); their length is twice the area.

        Returns
        -------
        numpy.ndarray of float64, (F, 3)
        """
        a, b, c = self._corners()
        return np.cross(b - a, c - a)

    def face_areas(self) -> np.ndarray:
        """Triangle areas.

        Returns
        -------
        numpy.ndarray of float64, (F,)
        """
        return 0.5 * np.linalg.norm(self.face_normals(), axis=1)

    def signed_volume(self) -> float:
        """Signed enclosed volume (divergence theorem); positive for a closed mesh whose
        faces are counter-clockwise seen from outside."""
        a, b, c = self._corners()
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def normalized(self) -> "Mesh":
        """This mesh centred on its bounding-box centre and scaled so that the farthest
        vertex lies at distance 1 (a unit bounding sphere about that centre)."""
        lo, hi = self.bounds().astype(np.float64)
        centred = self.vertices - 0.5 * (lo + hi)
        radius = float(np.linalg.norm(centred, axis=1).max())
        if radius <= 0:
            raise ValueError(f"mesh {self.name!r} has all vertices at one point")
        return dataclasses.replace(self, vertices=centred / radius)

    # ---- writers ----------------------------------------------------------------------------

    def save_obj(self, path: PathLike) -> Path:
        """Write a Wavefront OBJ file (z up, front +x: the vertices as stored).

        Load it back with ``Renderer.load(path, up="+z", forward="+x")``: without them the
        loader reads OBJ in the axes most OBJ files use (+y up, front -z), and the mesh turns.
        PLY and glTF files written here load right with the defaults.

        Vertex colours, when present, go into the common ``v x y z r g b`` extension (floats
        in [0, 1]; alpha is dropped). Texture coordinates go into ``vt`` lines (OBJ's v is up,
        as here). With a texture, ``<stem>.mtl`` and ``<stem>.png`` are written beside the OBJ
        and the material's ``map_Kd`` names the PNG.

        Parameters
        ----------
        path : str or os.PathLike
            Output file; must end in ``.obj``.

        Returns
        -------
        pathlib.Path
            The OBJ file's path.
        """
        path = _check_suffix(path, ".obj")
        label = _token(self.name)
        out = [f"# {label}: {self.n_vertices} vertices, {self.n_faces} triangles; "
               "written by orbitnet.meshes (z up, front +x)"]
        if self.texture is not None:
            mtl, png = path.with_suffix(".mtl"), path.with_suffix(".png")
            png.write_bytes(encode_png(self.texture))
            mtl.write_text(
                f"# written by orbitnet.meshes\nnewmtl {label}_material\n"
                "Ka 0 0 0\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\n"
                f"map_Kd {png.name}\n"
            )
            out.append(f"mtllib {mtl.name}")
        out.append(f"o {label}")
        if self.colors is not None:
            rows = np.hstack([self.vertices, self.colors[:, :3] / 255.0])
            out += _rows("v %.9g %.9g %.9g %.6g %.6g %.6g", rows)
        else:
            out += _rows("v %.9g %.9g %.9g", self.vertices)
        one = self.faces.astype(np.int64) + 1
        if self.uvs is not None:
            out += _rows("vt %.9g %.9g", self.uvs)
            if self.texture is not None:
                out.append(f"usemtl {label}_material")
            out += _rows("f %d/%d %d/%d %d/%d", np.repeat(one, 2, axis=1))
        else:
            out += _rows("f %d %d %d", one)
        path.write_text("\n".join(out) + "\n")
        return path

    def save_ply(self, path: PathLike) -> Path:
        """Write an ASCII PLY file (z up, as stored).

        Vertex properties ``x y z`` (float), ``red green blue alpha`` (uchar) when colours
        are present and ``s t`` (float, v up) when uvs are present; faces as
        ``vertex_indices`` lists. With a texture, ``<stem>.png`` is written beside the PLY and
        named by a ``comment TextureFile`` header line (the convention assimp reads).

        Parameters
        ----------
        path : str or os.PathLike
            Output file; must end in ``.ply``.

        Returns
        -------
        pathlib.Path
            The PLY file's path.
        """
        path = _check_suffix(path, ".ply")
        head = ["ply", "format ascii 1.0",
                f"comment {_token(self.name)} written by orbitnet.meshes (z up, front +x)"]
        if self.texture is not None:
            png = path.with_suffix(".png")
            png.write_bytes(encode_png(self.texture))
            head.append(f"comment TextureFile {png.name}")
        head += [f"element vertex {self.n_vertices}",
                 "property float x", "property float y", "property float z"]
        cols: List[np.ndarray] = [self.vertices.astype(np.float64)]
        fmt = ["%.9g"] * 3
        if self.colors is not None:
            head += [f"property uchar {c}" for c in ("red", "green", "blue", "alpha")]
            cols.append(self.colors.astype(np.float64))
            fmt += ["%d"] * 4
        if self.uvs is not None:
            head += ["property float s", "property float t"]
            cols.append(self.uvs.astype(np.float64))
            fmt += ["%.9g"] * 2
        head += [f"element face {self.n_faces}", "property list uchar int vertex_indices", "end_header"]
        body = _rows(" ".join(fmt), np.hstack(cols))
        body += _rows("3 %d %d %d", self.faces)
        path.write_text("\n".join(head + body) + "\n")
        return path

    def save_gltf(self, path: PathLike, embed_texture: bool = True) -> Path:
        """Write a glTF 2.0 file (``.gltf`` JSON, one embedded base64 buffer).

        glTF is y-up and an asset's front faces +Z (its left side then faces +X). The writer
        maps this module's z-up, front +x, left +y frame onto glTF's with the rotation

            X_gltf = y,   Y_gltf = z,   Z_gltf = x

        (a cyclic permutation, determinant +1, so windings stay counter-clockwise). An
        importer recovers our frame with x = Z_gltf, y = X_gltf, z = Y_gltf, i.e. "up +Y,
        forward +Z". Texture coordinates are flipped to glTF's top-left origin:
        (s, t) = (u, 1 - v). Vertex colours become ``COLOR_0`` (normalised unsigned bytes,
        RGBA), multiplied by the material's base colour (texture or white).

        Parameters
        ----------
        path : str or os.PathLike
            Output file; must end in ``.gltf``.
        embed_texture : bool
            Embed the texture as a ``data:image/png;base64`` URI (otherwise the texture is
            written to ``<stem>.png`` beside the file and referenced by name).

        Returns
        -------
        pathlib.Path
            The glTF file's path.
        """
        path = _check_suffix(path, ".gltf")
        pos = np.ascontiguousarray(self.vertices[:, [1, 2, 0]], dtype=np.float32)  # (V, 3) glTF axes
        chunks: List[bytes] = []
        views: List[dict] = []
        accessors: List[dict] = []

        def add(data: np.ndarray, target: int, component: int, type_: str, **extra) -> int:
            offset = sum(len(c) for c in chunks)
            raw = np.ascontiguousarray(data).tobytes()
            chunks.append(raw + b"\0" * (-len(raw) % 4))  # keep every view 4-byte aligned
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(raw), "target": target})
            accessors.append({"bufferView": len(views) - 1, "componentType": component,
                              "count": len(data), "type": type_, **extra})
            return len(accessors) - 1

        float_, ubyte, uint = 5126, 5121, 5125
        attributes = {"POSITION": add(pos, 34962, float_, "VEC3",
                                      min=pos.min(axis=0).tolist(), max=pos.max(axis=0).tolist())}
        if self.colors is not None:
            attributes["COLOR_0"] = add(self.colors, 34962, ubyte, "VEC4", normalized=True)
        if self.uvs is not None:
            st = np.stack([self.uvs[:, 0], 1.0 - self.uvs[:, 1]], axis=1).astype(np.float32)
            attributes["TEXCOORD_0"] = add(st, 34962, float_, "VEC2")
        indices = add(self.faces.astype(np.uint32).reshape(-1), 34963, uint, "SCALAR")

        blob = b"".join(chunks)
        pbr: dict = {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}
        doc: dict = {
            "asset": {"version": "2.0", "generator": "orbitnet.meshes",
                      "extras": {"axes": "X_gltf = y, Y_gltf = z, Z_gltf = x of a z-up, front +x mesh"}},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "name": self.name}],
            "meshes": [{"name": self.name, "primitives": [
                {"attributes": attributes, "indices": indices, "material": 0, "mode": 4}]}],
            "materials": [{"name": f"{self.name}_material", "pbrMetallicRoughness": pbr}],
            "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(blob).decode("ascii")}],
            "bufferViews": views,
            "accessors": accessors,
        }
        if self.texture is not None:
            png = encode_png(self.texture)
            if embed_texture:
                uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
            else:
                png_path = path.with_suffix(".png")
                png_path.write_bytes(png)
                uri = png_path.name
            pbr["baseColorTexture"] = {"index": 0, "texCoord": 0}
            doc["images"] = [{"uri": uri}]
            doc["samplers"] = [{"magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071}]
            doc["textures"] = [{"source": 0, "sampler": 0}]
        path.write_text(json.dumps(doc, indent=1))
        return path


def _check_suffix(path: PathLike, suffix: str) -> Path:
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise ValueError(f"path must end in {suffix}, got {str(path)!r}")
    return path


def _token(name: str) -> str:
    """`name` with whitespace replaced, safe for OBJ/MTL/PLY tokens."""
    return "_".join(name.split()) or "mesh"


def _rows(fmt: str, a: np.ndarray) -> List[str]:
    return [fmt % tuple(row) for row in a.tolist()]


def encode_png(image) -> bytes:
    """Encode an 8-bit RGB or RGBA image as PNG (no filtering, zlib level 6).

    Parameters
    ----------
    image : array_like of uint8, (H, W, 3) or (H, W, 4)
        Row 0 is the top of the image.

    Returns
    -------
    bytes
        The PNG file's contents.
    """
    img = _as_uint8("image", image)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"image must have shape (H, W, 3) or (H, W, 4), got {img.shape}")
    h, w, c = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * c)], axis=1)  # filter 0

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------------------------
# Simple solids
# --------------------------------------------------------------------------------------------


def _face_colors(colors, n: int, what: str) -> np.ndarray:
    c = _as_uint8("colors", colors)
    if c.ndim == 1:
        c = np.broadcast_to(c, (n, len(c)))
    if c.shape not in ((n, 3), (n, 4)):
        raise ValueError(f"{what} colors must have shape ({n}, 4), ({n}, 3), (4,) or (3,), got {c.shape}")
    if c.shape[1] == 3:
        c = np.concatenate([c, np.full((n, 1), 255, np.uint8)], axis=1)
    return c


def cube(size: float = 1.0, colors=CUBE_FACE_COLORS) -> Mesh:
    """An axis-aligned cube centred on the origin, one flat colour per face.

    Each face has its own four vertices (24 in all, 12 triangles) so colours stay flat, and
    uvs spanning [0, 1]^2 on every face (no texture).

    Parameters
    ----------
    size : float
        Edge length.
    colors : array_like of uint8, (6, 4) or (6, 3) or (4,) or (3,)
        Face colours in the order +x, -x, +y, -y, +z, -z (default `CUBE_FACE_COLORS`,
        all distinct), or one colour for all faces.

    Returns
    -------
    Mesh
        vertices (24, 3) float32, faces (12, 3) int32, colors (24, 4) uint8, uvs (24, 2).
    """
    if not size > 0:
        raise ValueError(f"size must be positive, got {size}")
    fc = _face_colors(colors, 6, "cube")
    b = _Builder()
    lo, hi = np.full(3, -size / 2), np.full(3, size / 2)
    order = {"+x": 0, "-x": 1, "+y": 2, "-y": 3, "+z": 4, "-z": 5}
    b.grid_box(_box_corners(lo, hi), ([0, 1],) * 3, lambda face, cell: fc[order[face]], with_uvs=True)
    return b.mesh("cube", with_uvs=True)


def tetrahedron(size: float = 1.0, colors=None) -> Mesh:
    """A regular tetrahedron centred on the origin, one flat colour per face.

    Its corners are those of a cube's alternate vertices, (1, 1, 1), (1, -1, -1),
    (-1, 1, -1), (-1, -1, 1), scaled to edge length `size`.

    Parameters
    ----------
    size : float
        Edge length.
    colors : array_like of uint8, (4, 4) or (4, 3), optional
        Colour of the face opposite each corner, in corner order (default red, green,
        blue, yellow).

    Returns
    -------
    Mesh
        vertices (12, 3) float32, faces (4, 3) int32, colors (12, 4) uint8.
    """
    if not size > 0:
        raise ValueError(f"size must be positive, got {size}")
    if colors is None:
        colors = [(220, 40, 40), (40, 180, 60), (40, 70, 220), (230, 210, 40)]
    fc = _face_colors(colors, 4, "tetrahedron")
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], np.float64) * size / (2 * np.sqrt(2))
    # Face i is opposite corner i, wound counter-clockwise seen from outside.
    tris = [(1, 3, 2), (0, 2, 3), (0, 3, 1), (0, 1, 2)]
    b = _Builder()
    for i, t in enumerate(tris):
        b.polygon(p[list(t)], fc[i])
    return b.mesh("tetrahedron")


def _quadrant_texture(n: int = 64) -> np.ndarray:
    tex = np.empty((n, n, 3), np.uint8)
    h = n // 2
    tl, tr, bl, br = QUAD_TEXTURE_COLORS
    tex[:h, :h], tex[:h, h:], tex[h:, :h], tex[h:, h:] = tl, tr, bl, br
    return tex


def textured_quad(texture=None, size: float = 1.0) -> Mesh:
    """A square in the plane x = 0 facing +x, textured.

    Seen from +x (looking towards -x, z up) the texture appears upright and unmirrored:
    u grows towards +y (the viewer's right), v towards +z.

    Parameters
    ----------
    texture : array_like of uint8, (H, W, 3) or (H, W, 4), optional
        Row 0 is the top. Default: 64 x 64 RGB in four quadrants, `QUAD_TEXTURE_COLORS`
        (top-left red, top-right green, bottom-left blue, bottom-right yellow).
    size : float
        Edge length.

    Returns
    -------
    Mesh
        vertices (4, 3) float32, faces (2, 3) int32, uvs (4, 2) float32, texture, no colours.
    """
    if not size > 0:
        raise ValueError(f"size must be positive, got {size}")
    h = size / 2
    vertices = [(0, -h, -h), (0, h, -h), (0, h, h), (0, -h, h)]
    uvs = [(0, 0), (1, 0), (1, 1), (0, 1)]
    tex = _quadrant_texture() if texture is None else texture
    return Mesh(vertices, [(0, 1, 2), (0, 2, 3)], uvs=uvs, texture=tex, name="quad")


def sphere(radius: float = 1.0, n_lat: int = 12, n_lon: int = 24,
           color=(200, 200, 200, 255)) -> Mesh:
    """A uv sphere centred on the origin, poles on the z axis, one colour.

    The seam (longitude 0, towards +x) and the poles have duplicated vertices so that the
    uvs are continuous: u = longitude / 2pi, v = 1 at the north (+z) pole, 0 at the south.

    Parameters
    ----------
    radius : float
    n_lat : int
        Bands from pole to pole (>= 2).
    n_lon : int
        Segments around the z axis (>= 3).
    color : array_like of uint8, (4,) or (3,)

    Returns
    -------
    Mesh
        vertices ((n_lat + 1) * (n_lon + 1), 3) float32, faces (2 * n_lon * (n_lat - 1), 3)
        int32, colors and uvs; 528 triangles by default.
    """
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if n_lat < 2 or n_lon < 3:
        raise ValueError(f"sphere needs n_lat >= 2 and n_lon >= 3, got n_lat={n_lat}, n_lon={n_lon}")
    theta = np.linspace(0, np.pi, n_lat + 1)[:, None]      # polar angle, (n_lat+1, 1)
    phi = np.linspace(0, 2 * np.pi, n_lon + 1)[None, :]    # longitude, (1, n_lon+1)
    xyz = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                                       np.cos(theta)), axis=-1)  # (n_lat+1, n_lon+1, 3)
    xyz[0, :] = (0, 0, 1)
    xyz[-1, :] = (0, 0, -1)
    uv = np.stack(np.broadcast_arrays(phi / (2 * np.pi), 1 - theta / np.pi), axis=-1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, bl = idx[:-1, :-1], idx[1:, :-1]    # a above b: a (i, j), b (i+1, j)
    c, d = idx[1:, 1:], idx[:-1, 1:]       # c (i+1, j+1), d (i, j+1)
    first = np.stack([a, bl, c], -1)[:-1]   # skip the south band, where b and c are the pole
    second = np.stack([a, c, d], -1)[1:]    # skip the north band, where a and d are the pole
    faces = np.concatenate([first.reshape(-1, 3), second.reshape(-1, 3)])
    n = len(idx.ravel())
    col = np.broadcast_to(_face_colors(color, 1, "sphere")[0], (n, 4))
    return Mesh(xyz.reshape(-1, 3) * radius, faces, colors=col, uvs=uv.reshape(-1, 2), name="sphere")


# --------------------------------------------------------------------------------------------
# Geometry builder: flat-coloured polygons, lofts and gridded hexahedra
# --------------------------------------------------------------------------------------------


def _box_corners(lo, hi) -> np.ndarray:
    """Corners (2, 2, 2, 3) of an axis-aligned box, indexed [x][y][z] by 0 = low, 1 = high."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    g = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), axis=-1)  # (2, 2, 2, 3)
    return lo + g * (hi - lo)


def _circle(center, axis, radius: float, n: int) -> np.ndarray:
    """n points (n, 3) on a circle around a horizontal `axis`, counter-clockwise about it
    (right-hand rule); the first point is the lowest."""
    axis = np.asarray(axis, np.float64)
    e1 = np.array([0.0, 0.0, -1.0])
    e2 = np.cross(axis, e1)                              # e1 x e2 = axis
    a = 2 * np.pi * np.arange(n) / n
    return np.asarray(center, np.float64) + radius * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)


class _Builder:
    """Accumulates flat-coloured faces; every polygon gets its own vertices."""

    def __init__(self) -> None:
        self._v: List[np.ndarray] = []
        self._c: List[np.ndarray] = []
        self._uv: List[np.ndarray] = []
        self._f: List[np.ndarray] = []
        self._n = 0

    def polygon(self, points, color, uvs=None) -> None:
        """A convex planar polygon (k, 3), counter-clockwise seen from outside, as a fan."""
        p = np.asarray(points, np.float64)
        k = len(p)
        self._v.append(p)
        self._c.append(np.tile(np.asarray(color, np.uint8), (k, 1)))
        self._uv.append(np.zeros((k, 2)) if uvs is None else np.asarray(uvs, np.float64))
        j = np.arange(1, k - 1)
        self._f.append(self._n + np.stack([np.zeros_like(j), j, j + 1], axis=1))
        self._n += k

    def loft(self, rings, side_color: Callable[[int, int], Sequence[int]],
             start_color, end_color) -> None:
        """A closed solid through rings (S, K, 3).

        Each ring is convex and counter-clockwise about the loft's axis; the first ring is
        at the axis' negative end, the last at its positive end (rings may share a plane, as
        for an annulus, as long as the profile does not fold). Side quad (s, k) joins ring
        points k, k+1 of rings s and s+1 and gets `side_color(s, k)`.
        """
        r = np.asarray(rings, np.float64)
        s_count, k_count = r.shape[:2]
        for s in range(s_count - 1):
            for k in range(k_count):
                k1 = (k + 1) % k_count
                self.polygon([r[s, k], r[s, k1], r[s + 1, k1], r[s + 1, k]], side_color(s, k))
        self.polygon(r[0][::-1], start_color)
        self.polygon(r[-1], end_color)

    def grid_box(self, corners, breaks, color: Callable[[str, Tuple[int, int, int]], Sequence[int]],
                 with_uvs: bool = False) -> None:
        """A hexahedron with planar faces, its surface divided into cells.

        `corners` (2, 2, 2, 3) are indexed [x][y][z] (0 = low side), oriented like the axes.
        `breaks` gives, per parameter axis, increasing values from 0 to 1; shared edges use
        the same breaks so the surface stays watertight. `color(face, cell)` gets the face
        ("+x", "-x", ..., "-z") and the cell's interval index along each axis (the face's
        own axis reads 0).
        """
        corners = np.asarray(corners, np.float64)
        br = [np.asarray(b, np.float64) for b in breaks]

        def point(t) -> np.ndarray:  # trilinear map of the unit cube
            c = corners
            c = c[0] * (1 - t[0]) + c[1] * t[0]
            c = c[0] * (1 - t[1]) + c[1] * t[1]
            return c[0] * (1 - t[2]) + c[1] * t[2]

        for axis in range(3):
            for side in (1, 0):
                # (u, v) tangent axes with u x v along the outward normal
                u, v = ((axis + 1) % 3, (axis + 2) % 3) if side else ((axis + 2) % 3, (axis + 1) % 3)
                face = ("+" if side else "-") + "xyz"[axis]
                for i in range(len(br[u]) - 1):
                    for j in range(len(br[v]) - 1):
                        quad, uv = [], []
                        for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                            t = [0.0, 0.0, 0.0]
                            t[axis], t[u], t[v] = float(side), br[u][i + du], br[v][j + dv]
                            quad.append(point(t))
                            uv.append((t[u], t[v]))
                        cell = [0, 0, 0]
                        cell[u], cell[v] = i, j
                        self.polygon(quad, color(face, tuple(cell)), uv if with_uvs else None)

    def box(self, lo, hi, color) -> None:
        self.grid_box(_box_corners(lo, hi), ([0, 1],) * 3, lambda face, cell: color)

    def mesh(self, name: str, with_uvs: bool = False) -> Mesh:
        return Mesh(np.concatenate(self._v), np.concatenate(self._f), colors=np.concatenate(self._c),
                    uvs=np.concatenate(self._uv) if with_uvs else None, name=name)


# --------------------------------------------------------------------------------------------
# Procedural cars
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class CarParams:
    """Proportions and options of a procedural car. Lengths in metres unless noted.

    `car_params` draws them at random; `procedural_car` builds the mesh.

    Attributes
    ----------
    length, width : float
        Body length (along x) and width (along y), without mirrors.
    ride_height : float
        Ground clearance: height of the body's underside.
    body_height : float
        From the underside to the beltline (where the windows start).
    cabin_height : float
        From the beltline to the roof.
    cabin_length : float
        Length of the cabin's base as a fraction of `length`.
    cabin_offset : float
        Centre of the cabin's base along x as a fraction of `length` (+ towards the front).
    windscreen_rake, rear_window_rake : float
        Horizontal run of the windscreen / rear window as fractions of the cabin's base.
    roof_width : float
        Roof width as a fraction of the cabin's base width.
    bonnet_drop, boot_drop : float
        How far the body's top falls towards the nose / tail, fractions of the beltline height.
    nose_taper, tail_taper : float
        Width of the nose / tail as fractions of `width`.
    front_overhang, rear_overhang : float
        Distance from the front / rear axle to the nose / tail, fractions of `length`.
    wheel_radius, wheel_width : float
    rim_fraction : float
        Rim radius as a fraction of `wheel_radius`.
    spoiler : bool
        A rear wing on posts above the boot.
    body_color : tuple of 4 int
        RGBA paint.
    wheel_segments : int
        Sides of each wheel's polygon (triangle count grows by 24 per step).
    """

    length: float = 4.3
    width: float = 1.78
    ride_height: float = 0.18
    body_height: float = 0.66
    cabin_height: float = 0.48
    cabin_length: float = 0.48
    cabin_offset: float = -0.03
    windscreen_rake: float = 0.3
    rear_window_rake: float = 0.2
    roof_width: float = 0.82
    bonnet_drop: float = 0.1
    boot_drop: float = 0.07
    nose_taper: float = 0.9
    tail_taper: float = 0.93
    front_overhang: float = 0.2
    rear_overhang: float = 0.21
    wheel_radius: float = 0.32
    wheel_width: float = 0.21
    rim_fraction: float = 0.62
    spoiler: bool = False
    body_color: Tuple[int, int, int, int] = (150, 22, 30, 255)
    wheel_segments: int = 12

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "CarParams":
        """Draw random proportions and paint; always the same draws in the same order."""
        u = rng.uniform
        length, width = u(3.6, 4.9), u(1.62, 1.92)
        ride, body = u(0.15, 0.24), u(0.58, 0.74)
        belt = ride + body
        values = dict(
            length=length, width=width, ride_height=ride, body_height=body,
            cabin_height=u(0.40, 0.56), cabin_length=u(0.40, 0.54), cabin_offset=u(-0.10, 0.03),
            windscreen_rake=u(0.22, 0.34), rear_window_rake=u(0.10, 0.30), roof_width=u(0.76, 0.88),
            bonnet_drop=u(0.06, 0.15), boot_drop=u(0.03, 0.14),
            nose_taper=u(0.86, 0.95), tail_taper=u(0.88, 0.97),
            front_overhang=u(0.17, 0.23), rear_overhang=u(0.18, 0.25),
            wheel_radius=belt * u(0.32, 0.39), wheel_width=u(0.17, 0.25), rim_fraction=u(0.55, 0.70),
            spoiler=bool(u() < 0.25), body_color=_sample_paint(rng),
        )
        return cls(**values)

    def check(self) -> None:
        """Raise ValueError when the proportions cannot make a well-formed car.

        Lights, plate and trim have fixed sizes in metres, so the body must be car-sized.
        """
        ranges = {"length": (2.5, 8.0), "width": (1.2, 2.6), "ride_height": (0.02, 0.6),
                  "body_height": (0.35, 1.5), "cabin_height": (0.2, 1.5), "wheel_radius": (0.1, 0.8),
                  "wheel_width": (0.05, 0.5)}
        for k, (lo, hi) in ranges.items():
            if not lo <= getattr(self, k) <= hi:
                raise ValueError(f"car {k} must lie in [{lo}, {hi}] m, got {getattr(self, k)}")
        fractions = ("cabin_length", "windscreen_rake", "rear_window_rake", "roof_width",
                     "bonnet_drop", "boot_drop", "nose_taper", "tail_taper", "front_overhang",
                     "rear_overhang", "rim_fraction")
        for k in fractions:
            if not 0 < getattr(self, k) < 1:
                raise ValueError(f"car {k} must lie in (0, 1), got {getattr(self, k)}")
        if self.windscreen_rake + self.rear_window_rake >= 0.9:
            raise ValueError("car windscreen_rake + rear_window_rake must be < 0.9 (the roof needs length), "
                             f"got {self.windscreen_rake + self.rear_window_rake}")
        lo, hi = self.cabin_offset - self.cabin_length / 2, self.cabin_offset + self.cabin_length / 2
        if lo <= -0.4 or hi >= 0.38:
            raise ValueError("car cabin must lie within x/length in (-0.4, 0.38), "
                             f"got [{lo:.3f}, {hi:.3f}] (cabin_offset +- cabin_length / 2)")
        if self.front_overhang + self.rear_overhang >= 0.8:
            raise ValueError("car front_overhang + rear_overhang must be < 0.8, "
                             f"got {self.front_overhang + self.rear_overhang}")
        belt = self.ride_height + self.body_height
        for end, drop in (("nose", self.bonnet_drop), ("tail", self.boot_drop)):
            height = belt * (1 - drop) - self.ride_height - 0.08
            if height < 0.25:
                raise ValueError(f"car {end} must be at least 0.25 m tall (body_height and the drop towards "
                                 f"the {end}), got {height:.3f}")
        for end, taper in (("nose", self.nose_taper), ("tail", self.tail_taper)):
            if self.width * taper < 1.0:
                raise ValueError(f"car {end} must be at least 1 m wide (width * {end}_taper), "
                                 f"got {self.width * taper:.3f}")
        if not isinstance(self.wheel_segments, (int, np.integer)) or self.wheel_segments < 3:
            raise ValueError(f"car wheel_segments must be >= 3, got {self.wheel_segments}")
        c = np.asarray(self.body_color)
        if c.shape != (4,) or not np.issubdtype(c.dtype, np.integer) or c.min() < 0 or c.max() > 255:
            raise ValueError(f"car body_color must be 4 ints in [0, 255] (RGBA), got {self.body_color}")


def _sample_paint(rng: np.random.Generator) -> Tuple[int, int, int, int]:
    """Car paint: about a third greys (white to black), the rest saturated hues."""
    grey, hue = rng.uniform(), rng.uniform()
    sat, val, level = rng.uniform(0.45, 0.9), rng.uniform(0.35, 0.92), rng.uniform(0.08, 0.92)
    rgb = (level, level, min(1.0, level * 1.03)) if grey < 0.35 else colorsys.hsv_to_rgb(hue, sat, val)
    color = tuple(int(round(255 * x)) for x in rgb) + (255,)
    if color in _RESERVED_COLORS:  # keep light, glass and tyre colours unique to those parts
        color = (color[0] ^ 1,) + color[1:]
    return color


def _rng(seed: Seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return np.random.default_rng(int(seed))
    raise ValueError(f"seed must be an int or a numpy.random.Generator, got {type(seed).__name__}")


def car_params(seed: Seed = 0, **overrides) -> CarParams:
    """Random car proportions for `seed`, with some fields fixed by `overrides`.

    All fields are drawn whatever the overrides, so overriding one field leaves the others
    as they were for that seed.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        An int gives the same car every time; a generator is advanced.
    **overrides
        Fields of `CarParams`, e.g. ``spoiler=True, body_color=(255, 255, 255, 255)``.

    Returns
    -------
    CarParams
    """
    params = CarParams.sample(_rng(seed))
    unknown = set(overrides) - {f.name for f in dataclasses.fields(CarParams)}
    if unknown:
        valid = ", ".join(f.name for f in dataclasses.fields(CarParams))
        raise ValueError(f"unknown car parameter(s) {sorted(unknown)}; valid: {valid}")
    if "body_color" in overrides:
        overrides["body_color"] = tuple(int(x) for x in _face_colors(overrides["body_color"], 1, "body")[0])
    params = dataclasses.replace(params, **overrides)
    params.check()
    return params


def _contrast(color) -> Tuple[int, ...]:
    """A colour that stands out from `color` a little: darker on light paint, lighter on dark."""
    rgb = np.asarray(color[:3], np.float64)
    lum = rgb @ (0.299, 0.587, 0.114) / 255
    out = rgb * 0.45 if lum > 0.3 else rgb * 0.5 + 105
    return tuple(int(round(x)) for x in out) + (255,)


def _build_car(p: CarParams, name: str) -> Mesh:
    paint = tuple(int(x) for x in p.body_color)
    L, W = p.length, p.width
    hw = W / 2
    belt = p.ride_height + p.body_height
    b = _Builder()

    # Body: a loft along +x through six hexagonal sections (underside, sides, shoulder
    # chamfers, top), tapering and falling towards the nose and tail.
    cw = ch = 0.07                                     # shoulder chamfer width and height
    cab_r = (p.cabin_offset - p.cabin_length / 2) * L  # cabin base, rear and front x
    cab_f = (p.cabin_offset + p.cabin_length / 2) * L
    bd, fd = p.boot_drop * belt, p.bonnet_drop * belt
    stations = np.array([  # x, half-width, underside z, top z
        (-L / 2, hw * p.tail_taper, p.ride_height + 0.08, belt - bd),
        (-0.4 * L, hw, p.ride_height, belt - 0.3 * bd),
        (cab_r, hw, p.ride_height, belt),
        (cab_f, hw, p.ride_height, belt),
        (0.38 * L, hw, p.ride_height, belt - 0.55 * fd),
        (L / 2, hw * p.nose_taper, p.ride_height + 0.06, belt - fd),
    ])
    rings = []
    for x, w, zb, zt in stations:
        zs = zt - ch
        # counter-clockwise about +x: up the left (+y) side, across the top, down the right side
        rings.append([(x, w, zb), (x, w, zs), (x, w - cw, zt), (x, -w + cw, zt), (x, -w, zs), (x, -w, zb)])
    b.loft(rings, lambda s, k: UNDERBODY_COLOR if k == 5 else paint, paint, paint)

    def top_at(x: float) -> float:
        return float(np.interp(x, stations[:, 0], stations[:, 3]))

    # Cabin (greenhouse): a hexahedron from the beltline to the roof; glass cells framed by
    # body-coloured pillars and rails.
    zb, zr = belt - 0.01, belt + p.cabin_height
    wb = hw - cw
    wr = wb * p.roof_width
    run = cab_f - cab_r
    roof_r, roof_f = cab_r + p.rear_window_rake * run, cab_f - p.windscreen_rake * run
    corners = np.empty((2, 2, 2, 3))
    for i in range(2):
        for j in range(2):
            sy = 1 if j else -1
            corners[i, j, 0] = ((cab_f if i else cab_r), sy * wb, zb)
            corners[i, j, 1] = ((roof_f if i else roof_r), sy * wr, zr)
    bx = [0, 0.12, 0.47, 0.53, 0.94, 1]   # C-pillar, rear side window, B-pillar, front side window, A-pillar
    by = [0, 0.06, 0.94, 1]               # pillars either side of windscreen and rear window
    bz = [0, 0.12, 0.9, 1]                # beltline strip, glass, roof rail

    def cabin_color(face: str, cell: Tuple[int, int, int]) -> Sequence[int]:
        ix, iy, iz = cell
        if face in ("+y", "-y") and iz == 1 and ix in (1, 3):
            return GLASS_COLOR
        if face in ("+x", "-x") and iy == 1 and iz == 1:
            return GLASS_COLOR
        return paint

    b.grid_box(corners, (bx, by, bz), cabin_color)

    # Wheels: tyre (tread, inner face, outer sidewall) and rim disc; the outer face stands
    # just proud of the body side so the whole wheel shows from the side.
    r, ww, n = p.wheel_radius, p.wheel_width, p.wheel_segments
    x_front = L / 2 - p.front_overhang * L
    x_rear = -L / 2 + p.rear_overhang * L
    for x in (x_front, x_rear):
        for sy in (1.0, -1.0):
            axis = np.array([0.0, sy, 0.0])
            outer = sy * (hw + 0.012)
            centre = np.array([x, outer - sy * ww / 2, r])
            wheel = [_circle(centre - axis * ww / 2, axis, r, n),
                     _circle(centre + axis * ww / 2, axis, r, n),
                     _circle(centre + axis * ww / 2, axis, r * p.rim_fraction, n)]
            b.loft(wheel, lambda s, k: TYRE_COLOR, TYRE_COLOR, RIM_COLOR)

    # Front: headlights near the top corners of the nose, a dark grille between them.
    nose_x, nose_w, nose_top = L / 2, hw * p.nose_taper, belt - fd
    for sy in (1.0, -1.0):
        y0, y1 = sorted((sy * (nose_w - 0.05), sy * (nose_w - 0.35)))
        b.box((nose_x - 0.03, y0, nose_top - 0.17), (nose_x + 0.012, y1, nose_top - 0.05), HEADLIGHT_COLOR)
    gw = nose_w - 0.39
    b.box((nose_x - 0.03, -gw, nose_top - 0.17), (nose_x + 0.008, gw, nose_top - 0.07), GRILLE_COLOR)

    # Rear: red tail lights near the top corners of the tail, a light number plate low down.
    tail_x, tail_w, tail_top, tail_bottom = -L / 2, hw * p.tail_taper, belt - bd, p.ride_height + 0.08
    for sy in (1.0, -1.0):
        y0, y1 = sorted((sy * (tail_w - 0.06), sy * (tail_w - 0.36)))
        b.box((tail_x - 0.012, y0, tail_top - 0.17), (tail_x + 0.03, y1, tail_top - 0.05), TAILLIGHT_COLOR)
    b.box((tail_x - 0.01, -0.26, tail_bottom + 0.06), (tail_x + 0.03, 0.26, tail_bottom + 0.17), PLATE_COLOR)

    # Side mirrors at the foot of the A-pillars, both sides.
    for sy in (1.0, -1.0):
        y0, y1 = sorted((sy * (wb - 0.04), sy * (hw + 0.13)))
        b.box((cab_f - 0.17, y0, belt + 0.04), (cab_f - 0.05, y1, belt + 0.15), paint)

    # Right-hand (-y) side only: fuel filler flap ahead of the rear wheel, exhaust at the back.
    # They break the mirror symmetry, so left and right can be told apart.
    fx = float(np.clip(x_rear + r + 0.14, -0.4 * L + 0.1, 0.38 * L - 0.1))  # on the flat side
    fz = belt - ch - 0.1
    b.box((fx - 0.085, -hw - 0.012, fz - 0.06), (fx + 0.085, -hw + 0.02, fz + 0.06), _contrast(paint))
    ey, ez, er = -(tail_w - 0.3), p.ride_height + 0.05, 0.035
    pipe = [_circle((tail_x + 0.25, ey, ez), (-1.0, 0.0, 0.0), er, 8),
            _circle((tail_x - 0.05, ey, ez), (-1.0, 0.0, 0.0), er, 8)]
    b.loft(pipe, lambda s, k: EXHAUST_COLOR, EXHAUST_COLOR, GRILLE_COLOR)

    if p.spoiler:
        wing_x0, wing_x1 = tail_x + 0.03, tail_x + 0.3
        top = top_at(wing_x1) + 0.1
        for sy in (1.0, -1.0):
            px = tail_x + 0.14
            y0, y1 = sorted((sy * 0.55 * tail_w, sy * (0.55 * tail_w + 0.05)))
            b.box((px - 0.04, y0, top_at(px) - 0.03), (px + 0.04, y1, top + 0.01), SPOILER_COLOR)
        b.box((wing_x0, -0.85 * tail_w, top), (wing_x1, 0.85 * tail_w, top + 0.04), SPOILER_COLOR)

    return b.mesh(name)


def procedural_car(seed: Seed = 0, **overrides) -> Mesh:
    """A recognisable low-poly car with random proportions and paint.

    Canonical pose: front towards +x, left side towards +y, z up, wheels standing on
    z = 0, body centred on x = y = 0; metres. Parts: a body tapering to bonnet and boot, a
    cabin with windscreen, rear and side windows (`GLASS_COLOR`) between body-coloured
    pillars, four wheels (`TYRE_COLOR` tyres, `RIM_COLOR` rims), headlights
    (`HEADLIGHT_COLOR`) and a grille at the front, tail lights (`TAILLIGHT_COLOR`) and a
    number plate at the back, mirrors at the front of the cabin on both sides, optionally a
    spoiler. Left and right differ in small details on the right (-y) side only: a fuel flap
    ahead of the rear wheel and the exhaust pipe.

    Every part is a closed solid with outward faces; each face has its own vertices, so
    colours are flat. 632 triangles (668 with the spoiler) at the default 12 wheel segments;
    each further segment adds 24.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        An int always gives the same car; a generator is advanced.
    **overrides
        Fields of `CarParams` to fix (see `car_params`); ValueError for unknown names or
        impossible proportions.

    Returns
    -------
    Mesh
        vertices (V, 3) float32, faces (F, 3) int32, colors (V, 4) uint8; no uvs.
    """
    params = car_params(seed, **overrides)
    name = "car" if isinstance(seed, np.random.Generator) else f"car_{int(seed)}"
    return _build_car(params, name)


def procedural_cars(n: int, seed: Seed = 0, **overrides) -> List[Mesh]:
    """`n` different procedural cars.

    Car i uses the i-th child of ``numpy.random.SeedSequence(seed)`` (or an integer drawn
    from `seed` when it is a generator), so sets drawn with different seeds are independent:
    use distinct seeds for training and test sets.

    Parameters
    ----------
    n : int
    seed : int or numpy.random.Generator
    **overrides
        Passed to every car (see `car_params`).

    Returns
    -------
    list of Mesh
        Named ``car_<seed>_<i>`` for an int seed.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if isinstance(seed, np.random.Generator):
        children = [int(s) for s in seed.integers(0, 2**63, size=n)]
        return [dataclasses.replace(procedural_car(s, **overrides), name=f"car_{s}") for s in children]
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ValueError(f"seed must be an int or a numpy.random.Generator, got {type(seed).__name__}")
    base = int(seed)
    cars = []
    for i, child in enumerate(np.random.SeedSequence(base).spawn(n)):
        mesh = _build_car(car_params(np.random.default_rng(child), **overrides), f"car_{base}_{i}")
        cars.append(mesh)
    return cars


# --------------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------------

#: Built-in meshes by name; each callable works without arguments.
BUILTIN: Dict[str, Callable[..., Mesh]] = {
    "cube": cube,
    "tetrahedron": tetrahedron,
    "quad": textured_quad,
    "sphere": sphere,
    "car": procedural_car,
}


def builtin_mesh(name: str, **kwargs) -> Mesh:
    """The built-in mesh `name` (a key of `BUILTIN`), made with `kwargs`."""
    try:
        make = BUILTIN[name]
    except KeyError:
        raise ValueError(f"unknown built-in mesh {name!r}; choose from {', '.join(BUILTIN)}") from None
    return make(**kwargs)
