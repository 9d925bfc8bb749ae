"""Constants shared by every part of orbitnet (a leaf: it imports nothing of the package).

The C++ core holds its own copy of the rules that both languages need (the mesh suffixes);
``tests/test_constants.py`` checks that the two agree.
"""

from __future__ import annotations

__all__ = [
    "ORBIT_K",
    "PAPER_ELEVATIONS",
    "MESH_SUFFIXES",
    "IMAGE_SUFFIXES",
    "SKIMAGE_PHOTOS",
    "ANTIALIAS_MODES",
    "DEFAULT_PROCEDURAL_CARS",
]

#: Views in one orbit: the turntable rotations 0, 10, ..., 350 degrees (paper section 3.1).
ORBIT_K = 36

#: The paper's elevations of training renders: -10, 0, ..., 50 degrees.
PAPER_ELEVATIONS: tuple[float, ...] = tuple(float(e) for e in range(-10, 51, 10))

#: Suffixes of mesh files that discovery picks up (lower case; matched case-insensitively).
MESH_SUFFIXES = frozenset(
    {
        ".obj",
        ".gltf",
        ".glb",
        ".ac",
        ".acc",
        ".ac3d",
        ".ply",
        ".fbx",
        ".dae",
        ".3ds",
        ".stl",
        ".off",
        ".blend",
        ".x",
        ".lwo",
        ".ms3d",
        ".b3d",
        ".3mf",
    }
)

#: The renderer's anti-aliasing modes (``Renderer(antialias=...)``), its default first: 2x and 4x
#: supersampling, 4x multisampling, none. The C++ core checks the same list.
ANTIALIAS_MODES = ("ssaa2", "ssaa4", "msaa4", "none")

#: Procedural cars in a live mesh set when neither their number nor ``--meshes`` is given.
DEFAULT_PROCEDURAL_CARS = 256

#: Suffixes of image files read from folders (lower case; matched case-insensitively).
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".webp"})

#: Photographs bundled with scikit-image used as default backgrounds (synthetic and medical
#: images of the same folder are left out).
SKIMAGE_PHOTOS = (
    "astronaut.png",
    "brick.png",
    "camera.png",
    "chelsea.png",
    "coffee.png",
    "coins.png",
    "grass.png",
    "gravel.png",
    "hubble_deep_field.jpg",
    "moon.png",
    "motorcycle_left.png",
    "motorcycle_right.png",
    "rocket.jpg",
)
