"""Texture decoding without OpenImageIO at start-up (docs/building.md, "Texture decoding").

The built-in codecs read TORCS's SGI textures and PNGs, so that OpenImageIO's ~260 shared
libraries stay unloaded; a format they do not read (TIFF) goes to OpenImageIO's plugin when the
build has one, in this process and in the isolated importer alike, and is a warning naming the
file when it has none or when ORBITNET_OIIO_PLUGIN switches it off. Each case runs in a fresh
process, whose mapped libraries it reports.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from PIL import Image

from orbitnet import meshes
from orbitnet.render import library_versions

CHILD = """
import json, sys, warnings
from orbitnet.render import Renderer
r = Renderer(size=32)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    m = r.load(sys.argv[1], up="+z", forward="+x", isolate=sys.argv[2] == "isolated", cache=False)
maps = open("/proc/self/maps").read()
print(json.dumps({"textures": m.textures, "oiio_mapped": "libOpenImageIO" in maps,
                  "warnings": [str(w.message) for w in caught]}))
"""

HAS_OIIO = "openimageio" in library_versions()


def load_in_child(path, mode: str = "in-process", **env: str) -> dict:
    e = dict(os.environ)
    e.update(env)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path), mode], capture_output=True, text=True, env=e, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


@pytest.fixture
def tiff_quad(tmp_path):
    """A textured quad whose texture is a TIFF (a format stb_image does not read)."""
    obj = meshes.textured_quad().save_obj(tmp_path / "quad.obj")
    Image.open(tmp_path / "quad.png").save(tmp_path / "quad.tif")
    (tmp_path / "quad.png").unlink()
    mtl = tmp_path / "quad.mtl"
    mtl.write_text(mtl.read_text().replace("quad.png", "quad.tif"))
    return obj


def test_sgi_and_png_textures_decode_without_loading_openimageio(torcs_dir, tmp_path):
    car = load_in_child(torcs_dir / "155-DTM" / "155-DTM.acc")
    assert car["textures"] >= 1 and not car["oiio_mapped"], car
    assert not [w for w in car["warnings"] if "texture" in w], car
    quad = load_in_child(meshes.textured_quad().save_obj(tmp_path / "quad.obj"))
    assert quad["textures"] == 1 and not quad["oiio_mapped"] and not quad["warnings"], quad


@pytest.mark.parametrize("mode", ["in-process", "isolated"])
def test_a_tiff_texture_goes_to_openimageio_when_the_build_has_it(tiff_quad, mode):
    got = load_in_child(tiff_quad, mode)
    if HAS_OIIO:
        assert got["textures"] == 1 and not got["warnings"], got
        # Loaded on demand: in this process for an in-process import, in the helper otherwise.
        assert got["oiio_mapped"] == (mode == "in-process"), got
    else:
        assert got["textures"] == 0 and not got["oiio_mapped"], got
        assert any("quad.tif: cannot read image" in w and "ORBIT_WITH_OIIO=OFF" in w for w in got["warnings"]), got


def test_an_empty_oiio_plugin_variable_switches_openimageio_off(tiff_quad):
    got = load_in_child(tiff_quad, ORBITNET_OIIO_PLUGIN="")
    assert got["textures"] == 0 and not got["oiio_mapped"], got
    assert any(
        "quad.tif: cannot read image" in w and "ORBITNET_OIIO_PLUGIN is empty" in w and "diffuse colour" in w
        for w in got["warnings"]
    ), got
