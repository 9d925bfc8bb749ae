"""The bare-GL baseline of benchmarks/render_bench.py --bare-gl draws what orbitnet draws.

Its speed is compared with orbitnet's only if both cover the same pixels: same camera, same
triangles, same batch of views. No timing here.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from orbitnet import meshes
from orbitnet.render import Renderer

BARE_GL = Path(__file__).resolve().parents[2] / "benchmarks" / "bare_gl.py"


def _bare_gl_module():
    spec = importlib.util.spec_from_file_location("bare_gl", BARE_GL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _normalised(mesh):
    """Vertices centred on their bounding-box centre and scaled to a unit sphere, as orbitnet's add()."""
    v = np.asarray(mesh.vertices, np.float64)
    v = v - (v.min(0) + v.max(0)) / 2
    return (v / np.linalg.norm(v, axis=1).max()).astype(np.float32)


@pytest.fixture(scope="module")
def bare_gl():
    try:
        return _bare_gl_module().BareGL(size=64, supersample=1)
    except (OSError, RuntimeError) as e:  # no EGL surfaceless platform here
        pytest.skip(f"bare-GL baseline unavailable: {e}")


@pytest.mark.parametrize("mesh", [meshes.tetrahedron(), meshes.procedural_car(0)], ids=["tetrahedron", "car"])
def test_bare_gl_covers_the_pixels_orbitnet_covers(bare_gl, mesh):
    v = _normalised(mesh)
    bare_gl.upload(v, np.tile([0.0, 0.0, 1.0], (len(v), 1)).astype(np.float32), np.asarray(mesh.faces))
    bare_gl.render(batch=2, K=12, elevation=20.0)
    renderer = Renderer(size=64, antialias="none")
    ref = renderer.add(mesh)
    ours = renderer.render_orbits([ref, ref], azimuths=12, elevations=[20])  # (2, 1, 12, 64, 64, 4)
    renderer.unload(ref)
    for b in range(2):
        for k in range(12):
            theirs, mine = bare_gl.view(b, k)[..., 3] > 127, ours[b, 0, k, ..., 3] > 127
            assert mine.sum() > 100, (b, k)  # the mesh is in view at all
            # Same silhouette up to rounding of the tile offset at a few edge pixels.
            assert (theirs != mine).sum() <= 4 + mine.sum() // 100, (b, k)
    # The views differ with the azimuth in both renderers, and alike.
    area = [int((bare_gl.view(0, k)[..., 3] > 127).sum()) for k in range(12)]
    assert len(set(area)) >= 3
    assert np.allclose(area, [(ours[0, 0, k, ..., 3] > 127).sum() for k in range(12)], rtol=0.02, atol=4)


def test_bare_gl_refuses_a_supersample_one_blit_cannot_filter():
    with pytest.raises(ValueError, match=r"supersample must be 1 or 2 .* got 4"):
        _bare_gl_module().BareGL(size=64, supersample=4)
