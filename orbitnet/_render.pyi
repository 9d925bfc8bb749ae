"""Type stub of the compiled module orbitnet._render (see orbitnet.render for the documented API)."""

from typing import Any

import numpy as np

class RenderError(RuntimeError): ...

def list_egl_devices() -> list[str]: ...
def library_versions() -> dict[str, str]: ...
def import_cache_settings() -> tuple[str, int]: ...
def memory_limit() -> tuple[int, str]: ...
def seed_for_object(seed: int, index: int) -> int: ...
def mesh_suffixes() -> list[str]: ...
def check_view_counts(elevations: int, azimuths: int) -> None: ...
def antialias_for_supersample(supersample: int) -> str: ...
def default_antialias() -> str: ...
def simplification_available() -> bool: ...

class Renderer:
    def __init__(
        self, size: int, antialias: str | None, texture_size: int, backend: str, device: int, require_hardware: bool
    ) -> None: ...
    def load(
        self,
        path: str,
        helper: str,
        isolate: bool,
        up: str,
        forward: str,
        normalize: bool,
        timeout: float,
        max_memory_mb: int,
        max_triangles: int | None,
        cache_dir: str,
        cache_max_bytes: int,
        deform: list[float],
        mirror: bool,
    ) -> tuple[int, list[str], int, int]: ...
    def add_mesh(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        colors: np.ndarray | None,
        uvs: np.ndarray | None,
        texture: np.ndarray | None,
        name: str,
        up: str,
        forward: str,
        normalize: bool,
        deform: list[float],
        mirror: bool,
    ) -> tuple[int, list[str], int, int]: ...
    def unload(self, handle: int) -> None: ...
    def has_mesh(self, handle: int) -> bool: ...
    def memory_needed(self, views: int) -> int: ...
    def check_memory(self, meshes: int, elevations: int, azimuths: int) -> None: ...
    def render_orbits(
        self,
        meshes: list[int],
        elevations: np.ndarray,
        offsets: np.ndarray,
        starts: np.ndarray | None,
        scales: np.ndarray | None,
        lighting: dict[str, float],
        distance: float,
        fov: float,
        seed: int,
        cull_backfaces: bool,
        out: np.ndarray,
    ) -> None: ...
    def info(self) -> dict[str, Any]: ...
    def stats(self) -> dict[str, int]: ...
