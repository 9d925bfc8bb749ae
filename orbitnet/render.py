"""Batched, headless turntable-orbit rendering (the Python face of the C++ renderer).

Conventions (shared with the C++ core and ``render_orbits``):

* World: right-handed, **z up**. Meshes are centred on their bounding-box centre and scaled to a
  unit bounding sphere. Canonical car pose: front towards +x, left side towards +y.
* Azimuth: the object's rotation about +z, counter-clockwise seen from above, in degrees. The
  camera sits on the +x side, so at azimuth 0 it faces the car's front and at 90 its right side.
* Elevation: the camera's angle above the ground plane, degrees in [-90, 90].
* Images: uint8 RGBA, shape ``(B, E, K, H, W, 4)``, row 0 the top of the image. RGB is the
  shaded colour over black (premultiplied by coverage) and alpha is coverage, so compositing on
  a background is ``rgb + (1 - alpha) * background`` (see :func:`composite`). Image files such
  as PNG hold straight alpha instead: :func:`save_image` converts (:func:`unpremultiply`).
* Memory: a call whose images and framebuffers would not fit in memory (:func:`memory_limit`)
  raises ``ValueError`` before anything is allocated.

Example
-------
>>> from orbitnet.render import Renderer
>>> r = Renderer(size=64)
>>> car = r.load("car.obj")
>>> imgs = r.render_orbits([car], azimuths=36, elevations=[-10, 20, 50])
>>> imgs.shape
(1, 3, 36, 64, 64, 4)
"""

from __future__ import annotations

import itertools
import os
import warnings
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Mapping, Sequence, Union

import numpy as np

from . import _render, render_args
from ._render import RenderError
from .imaging import composite, save_image, unpremultiply  # noqa: F401  (re-exported)

__all__ = [
    "Renderer",
    "MeshRef",
    "Lighting",
    "Deformation",
    "RenderError",
    "RenderWarning",
    "composite",
    "unpremultiply",
    "save_image",
    "memory_limit",
    "seed_for_object",
    "library_versions",
    "import_cache_settings",
    "list_egl_devices",
    "import_helper_path",
]


class RenderWarning(UserWarning):
    """A non-fatal problem while loading a mesh (a missing texture, for example)."""


@dataclass(frozen=True)
class Lighting:
    """Ambient + one directional light, fixed in the world while the object turns.

    ``azimuth``/``elevation`` give the direction towards the light in degrees. ``jitter`` in
    [0, 1] varies the light per object (direction up to +-90/+-30 degrees, ambient +-0.15,
    diffuse x(1 +- 0.3)), reproducibly from the ``seed`` of :meth:`Renderer.render_orbits` and
    the object's position in the batch (see :func:`seed_for_object`).
    """

    ambient: float = 0.35
    diffuse: float = 0.75
    specular: float = 0.15
    azimuth: float = 30.0
    elevation: float = 50.0
    jitter: float = 0.0


@dataclass(frozen=True)
class MeshRef:
    """A mesh resident in one :class:`Renderer`'s GPU cache.

    Handles count from 1 in every renderer, so the same handle names different meshes in two
    renderers: a ref records the renderer that made it (``renderer_id``), and any other renderer
    refuses it with ``ValueError``. A bare integer handle is taken as it is.
    """

    handle: int
    name: str
    triangles: int
    textures: int
    renderer_id: int = 0  # Renderer._id of its renderer; 0: not recorded (checked like an int)

    def __int__(self) -> int:
        return self.handle


MeshLike = Union[MeshRef, int]


@dataclass(frozen=True)
class Deformation:
    """A smooth change of a car body's proportions, and its mirror image: geometric augmentation.

    Applied in the mesh's canonical frame (front +x, left +y, up +z), before the turntable turn,
    so a view at azimuth ``a`` is still the view of a car whose front faces the camera at
    ``a = 0``: azimuth labels stay exact. Regions are fractions of the bounding box (``u`` from
    the rear, 0, to the front, 1; ``v`` from the ground, 0, to the roof, 1); each stretch is
    within [-0.5, 0.5] and 0 leaves its region as it was (``orbit::MeshDeformation`` in
    renderer/include/orbit/mesh_transform.hpp; training: docs/training.md).

    Attributes
    ----------
    front_overhang, rear_overhang, wheelbase : float
        Relative stretch along the length of the part ahead of the front wheels (``u > 0.88``),
        behind the rear wheels (``u < 0.12``) and between the wheels (``0.32 < u < 0.68``),
        blended smoothly; where typical wheels sit the body only moves.
    roof : float
        Relative stretch of the height above ``v = 0.5..0.65``: + raises the roof line.
    taper : float
        The width shrinks towards the roof by ``taper`` (tumblehome); negative widens the top.
    mirror : bool
        Swap the car's left and right (``y -> -y``), faces rewound and normals kept outward. A
        view of the mirror image at azimuth ``a`` is the horizontally flipped view of the
        original at ``-a`` (with a light in the x-z plane).
    """

    front_overhang: float = 0.0
    rear_overhang: float = 0.0
    wheelbase: float = 0.0
    roof: float = 0.0
    taper: float = 0.0
    mirror: bool = False


def _deform_args(deform) -> tuple[list[float], bool]:
    """load's and add_mesh's ``deform`` as the binding's (stretches, mirror); the core checks ranges."""
    if deform is None:
        return [], False
    if isinstance(deform, Mapping):
        known = {f.name for f in fields(Deformation)}
        if set(deform) - known:
            raise ValueError(f"unknown deform keys {sorted(set(deform) - known)}; known: {sorted(known)}")
        deform = Deformation(**deform)
    if not isinstance(deform, Deformation):
        raise ValueError(f"deform must be a Deformation, a mapping or None, got {type(deform).__name__}")
    names = ("front_overhang", "rear_overhang", "wheelbase", "roof", "taper")
    stretch = [render_args.number(name, getattr(deform, name)) for name in names]
    return ([] if not any(stretch) else stretch), render_args.flag("mirror", deform.mirror)


def import_helper_path() -> str:
    """Path of the ``orbit_import`` executable that isolates assimp in a child process.

    ``ORBITNET_IMPORT_HELPER`` overrides the copy shipped inside the package.
    """
    env = os.environ.get("ORBITNET_IMPORT_HELPER")
    if env:
        return env
    # Beside the compiled module (in an editable install that is site-packages, not the sources).
    return str(Path(_render.__file__).resolve().parent / "bin" / "orbit_import")


def list_egl_devices() -> list[str]:
    """Descriptions of the EGL devices this process can see (``software``/``hardware``, DRM node, CUDA index)."""
    return list(_render.list_egl_devices())


def import_cache_settings() -> dict:
    """Where the import cache lives and how large it may grow, as the environment says.

    Returns
    -------
    dict
        ``{"dir": str or None, "max_bytes": int}``: ``ORBITNET_CACHE_DIR`` (unset:
        ``$XDG_CACHE_HOME/orbitnet/meshes`` or ``~/.cache/orbitnet/meshes``; set to ``""``: the
        cache is off, ``dir`` is None) and ``ORBITNET_CACHE_MAX_BYTES`` (bytes, or with a binary
        suffix such as ``"512M"`` or ``"2G"``; default 2 GiB). :meth:`Renderer.load` with
        ``cache=True`` uses them.

    Raises
    ------
    ValueError
        ``ORBITNET_CACHE_MAX_BYTES`` is not a positive number of bytes.
    """
    folder, max_bytes = _render.import_cache_settings()
    return {"dir": folder or None, "max_bytes": int(max_bytes)}


def _import_cache(cache) -> tuple[str, int]:
    """load's ``cache`` as the core's (folder, size limit); folder "" for none."""
    if cache is False:
        return "", 1
    folder, max_bytes = _render.import_cache_settings()
    return (folder if cache is True else render_args.folder("cache", cache)), max_bytes


def _import_limits(timeout, max_memory_mb) -> tuple[float, int]:
    """load's ``timeout`` and ``max_memory_mb`` as the binding's; the timeout's value is the core's rule."""
    if not isinstance(timeout, (int, float)):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    if isinstance(max_memory_mb, bool) or not isinstance(max_memory_mb, (int, np.integer)) or max_memory_mb < 0:
        raise ValueError(f"max_memory_mb must be a non-negative integer, got {max_memory_mb!r}")
    return float(timeout), int(max_memory_mb)


def library_versions() -> dict[str, str]:
    """Versions of the libraries that read mesh and image files (assimp, OpenImageIO)."""
    return dict(_render.library_versions())


def seed_for_object(seed: int, index: int) -> int:
    """The seed that lights one mesh rendered alone as object ``index`` of a batch is lit.

    Lighting jitter is drawn per object from ``seed`` and the object's position in the batch
    (``meshes[index]``), so the same mesh is lit differently at another position or in another
    batch. ``render_orbits([m], seed=seed_for_object(seed, b), ...)`` gives, pixel for pixel,
    the views that ``render_orbits(batch, seed=seed, ...)`` gives ``batch[b] = m`` (with the same
    lighting, elevations, start azimuth and scale). Without jitter no pixel depends on the
    position and the seed does not matter.

    Parameters
    ----------
    seed : int
        The batch's seed, in [0, 2**64).
    index : int
        The object's position in the batch, >= 0.

    Returns
    -------
    int
        A seed in [0, 2**64).
    """
    seed = render_args.seed(seed)
    if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) or not 0 <= index < 2**64:
        raise ValueError(f"index must be a non-negative integer (a position in the batch), got {index!r:.80}")
    return int(_render.seed_for_object(seed, int(index)))


def memory_limit() -> int:
    """The most memory, in bytes, that one :meth:`Renderer.render_orbits` call may hold.

    The environment variable ``ORBITNET_MEMORY_LIMIT`` when set (bytes, or a number with a K,
    M, G or T suffix in powers of 1024, such as ``8G``); otherwise the machine's physical memory,
    lowered to the process's cgroup memory limit when one is set. A call whose output
    (``B * E * K * H * W * 4`` bytes) plus the framebuffers of one pass
    (:meth:`Renderer.memory_needed`) exceeds it raises ``ValueError`` before anything is
    allocated, whether the output is allocated by the call or passed as ``out=``. The C++ core
    and the ``render_orbits`` tool apply the same rule. Requests within the bound can still fail
    when other programs hold the memory: set ``ORBITNET_MEMORY_LIMIT`` lower on a shared machine,
    or higher to use swap or a file-backed ``out`` (``numpy.memmap``).
    """
    return int(_render.memory_limit()[0])


def _lighting(lighting) -> dict[str, float]:
    """render_orbits' ``lighting`` as the mapping the binding takes (missing keys: the defaults)."""
    if lighting is None:
        return {}
    if isinstance(lighting, Lighting):
        return {k: render_args.number(f"lighting {k}", v) for k, v in asdict(lighting).items()}
    if isinstance(lighting, Mapping):
        known = {f.name for f in fields(Lighting)}
        unknown = set(lighting) - known
        if unknown:
            raise ValueError(f"unknown lighting keys {sorted(unknown)}; known: {sorted(known)}")
        return {k: render_args.number(f"lighting {k}", v) for k, v in lighting.items()}
    raise ValueError(f"lighting must be a Lighting, a mapping or None, got {type(lighting).__name__}")


_renderer_ids = itertools.count(1)  # MeshRef.renderer_id: which renderer a ref belongs to


class Renderer:
    """A GPU-resident mesh cache and the batched orbit renderer drawing from it.

    Parameters
    ----------
    size : int
        H = W of every view in pixels (default 64, the paper's input size).
    backend : str
        ``"auto"`` (EGL device, then EGL surfaceless, then OSMesa), ``"egl"``, ``"egl-device"``,
        ``"egl-surfaceless"`` or ``"osmesa"``. With ``"auto"`` the environment variable
        ``ORBITNET_GL_BACKEND`` chooses when set.
    device : int or None
        EGL device index; with ``CUDA_VISIBLE_DEVICES`` set it is the CUDA index. ``None``
        picks the first hardware GPU, else the software device.
    antialias : str, optional
        Anti-aliasing mode: ``"none"``; ``"ssaa2"`` (drawn at ``2 * size`` and box-filtered down,
        4 samples a pixel); ``"ssaa4"`` (16 samples); ``"msaa4"`` (a 4x multisampled framebuffer,
        resolved). Default (``None``): the core's default, ``"ssaa2"``, chosen from the quality and
        speed figures in BENCHMARKS.md ("Anti-aliasing": on a software rasteriser ``"msaa4"``
        took 1.5-2.1x the time and was further from a 64-sample reference). Every mode is deterministic and a view's
        pixels never depend on its place in the batch; alpha is the covered fraction of a pixel.
    supersample : int, optional
        The older spelling of ``antialias``, kept for existing callers: 1 is ``"none"``, 2
        ``"ssaa2"``, 4 ``"ssaa4"``. Give one of the two, not both.
    texture_size : int
        Textures are resampled to this square power-of-two size on upload (256).
    require_hardware : bool
        Raise :class:`RenderError` rather than render on a software rasteriser.

    Notes
    -----
    The GL context is created once per process and shared by all renderers of that process. A
    renderer must be used in the process that created it: after ``fork()`` (DataLoader workers)
    create a new one in the child, lazily.
    """

    def __init__(
        self,
        size: int = 64,
        backend: str = "auto",
        device: int | None = None,
        supersample: int | None = None,
        texture_size: int = 256,
        require_hardware: bool = False,
        antialias: str | None = None,
    ):
        for name, value in (("size", size), ("supersample", supersample), ("texture_size", texture_size)):
            if value is None and name == "supersample":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if antialias is not None and not isinstance(antialias, str):
            raise ValueError(f"antialias must be a mode name such as 'ssaa2' or 'msaa4', got {antialias!r:.80}")
        if supersample is not None:
            if antialias is not None:
                raise ValueError(
                    f"give antialias or supersample, not both (got antialias={antialias!r}, "
                    f"supersample={supersample!r})"
                )
            antialias = _render.antialias_for_supersample(int(supersample))
        if device is not None and (isinstance(device, bool) or not isinstance(device, (int, np.integer)) or device < 0):
            raise ValueError(f"device must be a non-negative integer or None, got {device!r}")
        self._pid = os.getpid()
        # With the process id: a ref pickled into another process (spawn) names no renderer there.
        self._id = (os.getpid() << 32) | next(_renderer_ids)
        hardware = render_args.flag("require_hardware", require_hardware)
        self._impl = _render.Renderer(
            int(size), antialias, int(texture_size), str(backend), -1 if device is None else int(device), hardware
        )
        self.size = int(size)
        self.antialias: str = self._impl.info()["antialias"]

    # -- helpers -------------------------------------------------------------------------------
    def _check_process(self) -> None:
        if os.getpid() != self._pid:
            raise RenderError(
                f"this Renderer was created in process {self._pid} and cannot be used after fork() "
                f"in process {os.getpid()}: create a new Renderer in each process (for example "
                "lazily inside the DataLoader worker)"
            )

    def _ref(self, result, name: str) -> MeshRef:
        handle, messages, triangles, textures = result
        for message in messages:
            warnings.warn(message, RenderWarning, stacklevel=3)
        return MeshRef(int(handle), name, int(triangles), int(textures), self._id)

    def _handle(self, mesh, what: str) -> int:
        """The handle of a MeshRef of this renderer or of an integer; ValueError naming `what`."""
        if isinstance(mesh, MeshRef):
            if mesh.renderer_id not in (0, self._id):
                raise ValueError(
                    f"{what} ({mesh.name!r}, handle {mesh.handle}) belongs to another Renderer: handles "
                    "are numbered per renderer, so here it would name a different mesh; load or add the "
                    "mesh in this renderer"
                )
            handle = mesh.handle
        elif isinstance(render_args.scalar(mesh), (int, np.integer)) and not isinstance(
            render_args.scalar(mesh), (bool, np.bool_)
        ):
            handle = int(render_args.scalar(mesh))
        else:
            raise ValueError(f"{what} must be a MeshRef or an integer handle, got {type(mesh).__name__} {mesh!r:.80}")
        if not 0 <= handle < 2**32:
            raise ValueError(f"unknown mesh handle {handle} ({what}): handles are integers in [0, 2**32)")
        return handle

    # -- meshes --------------------------------------------------------------------------------
    def load(
        self,
        path: str | os.PathLike,
        up: str = "auto",
        forward: str = "auto",
        normalize: bool = True,
        isolate: bool = True,
        timeout: float = 60.0,
        max_memory_mb: int = 4096,
        max_triangles: int | None = None,
        cache: bool | str | os.PathLike = True,
        deform: Deformation | Mapping | None = None,
    ) -> MeshRef:
        """Import a mesh file with assimp, normalise it and upload it.

        Parameters
        ----------
        path : str or PathLike
            Any format assimp reads (OBJ, glTF/GLB, AC3D, PLY, FBX, DAE, STL, ...).
        up, forward : str
            The file's axes pointing up and towards the object's front (``"+y"``, ``"-z"``, ...).
            ``"auto"`` uses per-format defaults: AC3D (TORCS) +y up / +x front; glTF +y / +z;
            PLY, STL, OFF +z / +x; OBJ and the rest (ShapeNetCore) +y / -z.
        normalize : bool
            Centre on the bounding-box centre and scale to a unit bounding sphere.
        isolate : bool
            Import in a child process (default), so that an importer crash or hang raises
            :class:`RenderError` instead of killing this process.
        timeout : float
            Seconds before an isolated import is killed.
        max_memory_mb : int
            Address-space limit of the isolated importer in MiB (0: none); some malformed files
            make assimp allocate without bound.
        max_triangles : int, optional
            A triangle budget: the mesh is simplified at import (in the isolated importer when
            ``isolate``) to at most this many triangles with meshoptimizer, one material at a
            time, keeping material borders and UV seams and every vertex's colour and uv. A
            mesh that cannot be brought that low is kept at the smallest count reached, with a
            :class:`RenderWarning` that gives it. ``None`` (default): no limit. BENCHMARKS.md
            ("Triangle budgets") has the image error and speed-up per budget.
        cache : bool or str or PathLike
            The import cache: ``True`` (default) the folder of :func:`import_cache_settings`, a
            path that folder, ``False`` none. A hit gives the import's mesh byte for byte; stale
            entries are rebuilt, damaged ones with a :class:`RenderWarning`; an unusable folder
            warns and imports without it (docs/renderer.md, "The import cache").
        deform : Deformation or mapping, optional
            Proportions changed and/or mirrored (:class:`Deformation`) after the import, which
            the import cache holds as the file has it. ``None``: as it is.

        Returns
        -------
        MeshRef

        Raises
        ------
        RenderError
            Missing, unreadable, corrupt or empty file, or degenerate geometry; the message names
            the file and the importer's reason. A missing texture only warns (:class:`RenderWarning`)
            and the material colour is used.
        ValueError
            Bad ``up``/``forward``/``timeout``, a ``max_triangles`` that is not a positive
            integer, ``max_triangles`` in a build without meshoptimizer, or a bad ``deform``.
        """
        self._check_process()
        path = os.fspath(path)
        result = self._impl.load(
            path,
            import_helper_path(),
            render_args.flag("isolate", isolate),
            str(up),
            str(forward),
            render_args.flag("normalize", normalize),
            *_import_limits(timeout, max_memory_mb),
            render_args.triangle_budget(max_triangles),
            *_import_cache(cache),
            *_deform_args(deform),
        )
        return self._ref(result, path)

    def add_mesh(
        self,
        vertices,
        faces,
        colors=None,
        uvs=None,
        texture=None,
        *,
        name: str = "mesh",
        normalize: bool = True,
        up: str = "+z",
        forward: str = "+x",
        deform: Deformation | Mapping | None = None,
    ) -> MeshRef:
        """Upload a mesh given as numpy arrays (procedural meshes, tests).

        Parameters
        ----------
        vertices : array_like, float, shape (V, 3)
            In the canonical frame unless ``up``/``forward`` say otherwise.
        faces : array_like, int, shape (F, 3)
            Triangles indexing ``vertices``.
        colors : array_like, shape (V, 3) or (V, 4), optional
            Vertex colours: integers (uint8 or any integer dtype) in [0, 255], or floats in
            [0, 1]. Other values, NaN and inf raise ``ValueError``.
        uvs : array_like, float, shape (V, 2), optional
            Texture coordinates, OpenGL convention: (0, 0) is the bottom-left of the texture.
        texture : array_like, uint8, shape (H, W, 3) or (H, W, 4), optional
            Row 0 is the top of the image. Requires ``uvs``.
        deform : Deformation or mapping, optional
            See :meth:`load`.

        Returns
        -------
        MeshRef
        """
        self._check_process()
        v = render_args.mesh_vertices(vertices, name)
        f = render_args.mesh_faces(faces)
        c = render_args.vertex_colors(colors, v.shape[0])
        uv = render_args.vertex_uvs(uvs, v.shape[0], name)
        t = render_args.mesh_texture(texture, uv is not None)
        stretch, mirror = _deform_args(deform)
        result = self._impl.add_mesh(
            v.astype(np.float32),
            f.astype(np.int64),
            c,
            uv,
            t,
            str(name),
            str(up),
            str(forward),
            render_args.flag("normalize", normalize),
            stretch,
            mirror,
        )
        return self._ref(result, str(name))

    def add(self, mesh, *, normalize: bool = True, deform: Deformation | Mapping | None = None) -> MeshRef:
        """Upload an :class:`orbitnet.meshes.Mesh` (built-in and procedural meshes); ``deform``: see :meth:`load`."""
        missing = [a for a in ("vertices", "faces", "colors", "uvs", "texture", "name") if not hasattr(mesh, a)]
        if missing:
            raise ValueError(
                f"mesh must be an orbitnet.meshes.Mesh, got {type(mesh).__name__} {mesh!r:.80} "
                f"(no {', '.join(missing)}); use add_mesh() for arrays and load() for files"
            )
        return self.add_mesh(
            mesh.vertices,
            mesh.faces,
            mesh.colors,
            mesh.uvs,
            mesh.texture,
            name=mesh.name,
            normalize=normalize,
            deform=deform,
        )

    def unload(self, mesh: MeshLike) -> None:
        """Free a mesh's GPU storage; the handle becomes invalid.

        ``mesh`` is a MeshRef of this renderer (one of another renderer raises ``ValueError``)
        or an integer handle.
        """
        self._check_process()
        self._impl.unload(self._handle(mesh, "mesh"))

    # -- rendering -----------------------------------------------------------------------------
    def render_orbits(
        self,
        meshes: Sequence[MeshLike] | MeshLike,
        azimuths: int | Sequence[float] = 36,
        elevations: float | Sequence[float] | np.ndarray = (0.0,),
        start_azimuths: float | Sequence[float] | None = None,
        lighting: Lighting | Mapping[str, float] | None = None,
        seed: int = 0,
        out: np.ndarray | None = None,
        distance: float = 3.0,
        fov: float = 40.0,
        cull_backfaces: bool = False,
        scales: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """Render the turntable orbit of every mesh at every elevation, in one batched pass.

        Parameters
        ----------
        meshes : MeshRef or int, or a sequence of them (B; a mesh may repeat)
            Meshes of this renderer: a MeshRef of another renderer raises ``ValueError``.
        azimuths : int or sequence of float
            ``K`` gives the orbit ``k * 360 / K`` for k in [0, K); a sequence gives the K azimuth
            offsets in degrees directly (continuous values, or a subset of orbit views).
        elevations : float, sequence (E,) or array (B, E)
            Degrees in [-90, 90]; 2-D gives each mesh its own elevations.
        start_azimuths : float or sequence (B,), optional
            Each mesh's azimuth at orbit index 0 in degrees (continuous; default 0).
        lighting : Lighting or mapping, optional
            See :class:`Lighting`.
        seed : int
            Seeds the per-object lighting jitter (same inputs, same images), in [0, 2**64). An
            object's jitter depends on the seed and on its position b in ``meshes``, so with
            jitter the same mesh is lit differently at another position; render it alone with
            ``seed=seed_for_object(seed, b)`` to get its views exactly. Everything else, and
            every pixel without jitter, is independent of the position in the batch.
        out : ndarray, uint8, shape (B, E, K, H, W, 4), optional
            Written in place (C-contiguous); returned.
        distance : float
            Camera distance in bounding-sphere radii (> 1).
        fov : float
            Vertical field of view in degrees.
        cull_backfaces : bool
            Skip triangles facing away from the camera (counter-clockwise is front). Only for
            closed, consistently wound meshes such as the procedural cars, whose images do not
            change; 1.3-1.8x faster on a software rasteriser.
        scales : sequence (3,) or array (B, 3), optional
            Scale of each mesh along its own canonical axes (x length, y width, z height), in
            (0, 1], applied before the turntable turn: stretches proportions without changing
            the azimuth (shape augmentation). Default: unscaled.

        Returns
        -------
        ndarray, uint8, shape (B, E, K, H, W, 4)

        Raises
        ------
        ValueError
            For arguments outside their contract, and for a call that needs more memory than
            :func:`memory_limit` (:meth:`memory_needed`), before anything is allocated; the
            message names meshes, elevations and azimuths, the bytes needed and the limit.
        """
        self._check_process()
        handles = self._handles(meshes)
        offsets, K = render_args.orbit_azimuths(azimuths)
        elev = render_args.elevations(elevations, B := len(handles))
        E = elev.shape[-1]
        self._check_memory(B, E, K)
        offsets = render_args.orbit_offsets(offsets, K)
        starts = render_args.start_azimuths(start_azimuths, B)
        scale = render_args.scales(scales, B)
        light = _lighting(lighting)
        seed = render_args.seed(seed)
        distance, fov = render_args.number("distance", distance), render_args.number("fov", fov)
        cull_backfaces = render_args.flag("cull_backfaces", cull_backfaces)
        out = render_args.output(out, (B, E, K, self.size, self.size, 4))
        if B == 0:
            return out
        self._impl.render_orbits(handles, elev, offsets, starts, scale, light, distance, fov, seed, cull_backfaces, out)
        return out

    def _check_memory(self, B: int, E: int, K: int) -> None:
        """Refuse a call of B x E x K views beyond the core's view counts or :func:`memory_limit`.

        Before anything of the call's size is allocated, and whether or not `out` is given: the
        same request gets the same answer (memory_limit()).
        """
        _render.check_view_counts(E, K)
        self._impl.check_memory(B, E, K)

    def _handles(self, meshes) -> list[int]:
        """The handles of render_orbits' ``meshes`` (one mesh or a sequence)."""
        if isinstance(meshes, (MeshRef, int, np.integer)):
            meshes = [meshes]
        try:
            if isinstance(meshes, (str, bytes)):
                raise TypeError
            meshes = list(meshes)
        except TypeError:
            raise ValueError(
                "meshes must be a MeshRef, an integer handle or a sequence of them, "
                f"got {type(meshes).__name__} {meshes!r:.80}"
            ) from None
        return [self._handle(m, f"meshes[{i}]") for i, m in enumerate(meshes)]

    def memory_needed(self, meshes: int, elevations: int = 1, azimuths: int = 1) -> int:
        """Bytes a :meth:`render_orbits` call of ``meshes x elevations x azimuths`` views holds.

        Its output, ``B * E * K * H * W * 4`` bytes, plus the framebuffers of one pass (at most
        256 MiB, or one view's when that is larger; GPU memory on a hardware GPU, host memory on
        a software rasteriser, counted either way). A call needing more than
        :func:`memory_limit` is refused.
        """
        for name, value in (("meshes", meshes), ("elevations", elevations), ("azimuths", azimuths)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        views = int(meshes) * int(elevations) * int(azimuths)
        return int(self._impl.memory_needed(min(views, 2**64 - 1)))

    # -- diagnostics ---------------------------------------------------------------------------
    def info(self) -> dict:
        """The backend, EGL device, GL_VENDOR, GL_RENDERER and GL_VERSION actually in use."""
        return dict(self._impl.info())

    def stats(self) -> dict:
        """Sizes of the GPU-resident cache (meshes, vertices, indices, texture layers, capacities)."""
        return dict(self._impl.stats())

    def __repr__(self) -> str:
        i = self.info()
        return f"Renderer(size={self.size}, backend={i['backend']!r}, gl_renderer={i['gl_renderer']!r})"
