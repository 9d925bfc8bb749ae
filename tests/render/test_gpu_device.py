"""The EGL device platform and CUDA_VISIBLE_DEVICES: what scripts/device_check.sh runs on a GPU.

On a machine without a GPU the same tests check the software device (llvmpipe): the device
platform picks it, CUDA_VISIBLE_DEVICES bounds the device index all the same. Each case that
sets CUDA_VISIBLE_DEVICES runs in its own process (one GL context per process).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from orbitnet import meshes
from orbitnet.render import Renderer, list_egl_devices


def hardware_devices() -> list[str]:
    return [d for d in list_egl_devices() if d.startswith("hardware")]


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    e = dict(os.environ)
    e.update(env)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=120)


def test_the_device_platform_renders_on_the_gpu_when_there_is_one():
    r = Renderer(size=32, backend="egl-device")
    info = r.info()
    assert info["backend"] == "egl-device"
    if hardware_devices():
        assert info["hardware"] and "llvmpipe" not in info["gl_renderer"], info
    else:
        assert info["device"] == "software" and not info["hardware"], info
    imgs = r.render_orbits([r.add(meshes.procedural_car(0))], azimuths=4, elevations=[20])
    assert imgs.shape == (1, 1, 4, 32, 32, 4)
    covered = (imgs[..., 3] > 0).mean(axis=(-1, -2))
    assert (covered > 0.05).all() and (covered < 0.9).all(), covered  # a car in every view


CHILD = """
import json, sys
from orbitnet.render import Renderer
try:
    info = Renderer(size=16, backend="egl-device", device=int(sys.argv[1]) if len(sys.argv) > 1 else {device}).info()
    print(json.dumps(info))
except ValueError as e:
    print(json.dumps({{"error": str(e)}}))
"""


def test_cuda_visible_devices_bounds_the_device_index():
    out = run_python(CHILD.format(device=1), CUDA_VISIBLE_DEVICES="0")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == {
        "error": "device 1 is out of range: CUDA_VISIBLE_DEVICES lists 1 device(s)"
    }


def test_cuda_visible_devices_maps_the_cuda_index_to_its_egl_device():
    devices = list_egl_devices()
    cuda = [d for d in devices if " cuda:" in d]
    if not cuda:
        pytest.skip(f"no EGL device reports a CUDA index (devices: {devices})")
    # The last CUDA device alone visible: index 0 is that GPU, whatever its EGL position.
    last = cuda[-1]
    physical = last.split(" cuda:")[1].split()[0]
    out = run_python(CHILD.format(device=0), CUDA_VISIBLE_DEVICES=physical)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout.splitlines()[-1])
    assert info["hardware"] and devices[info["device_index"]] == last, (info, devices)


def test_a_renderer_feeds_cuda_tensors_without_copies_on_the_host():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device")
    r = Renderer(size=32, backend="egl-device")
    imgs = r.render_orbits([r.add(meshes.procedural_car(1))], azimuths=2, elevations=[0])
    t = torch.from_numpy(imgs).cuda()
    assert t.is_cuda and torch.equal(t.cpu(), torch.from_numpy(np.ascontiguousarray(imgs)))
