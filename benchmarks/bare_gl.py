"""A bare-GL baseline for orbitnet's batched orbit workload, in this process, through ctypes.

What one GL context of this machine does with nothing else in the way, following the team's probe
(``../shared/tools/glprobe.cpp``): EGL surfaceless, all B x K views of a batch in one tiled atlas
framebuffer (tile offset in the vertex shader, four clip distances), one instanced draw, one
``glReadPixels``; supersampling 2 draws the atlas twice as large and box-filters it by one linear
``glBlitFramebuffer``. Flat grey shading, one directional light, no texture. The camera is
orbitnet's (look-at from azimuth 0 at the elevation, glm's perspective with orbitnet's near and far
planes, the object turned by k * 360 / K about +z), so a tile covers the pixels orbitnet's view
covers; unlike glprobe, whose camera sits a quarter turn away.

The pixels come back as the atlas (rows bottom first, as GL stores them); :meth:`BareGL.view` cuts
one view out, top row first, to compare with orbitnet's ``(B, E, K, H, W, 4)`` output.
"""

from __future__ import annotations

import ctypes as C
import math

import numpy as np

EGL_PLATFORM_SURFACELESS_MESA = 0x31DD
EGL_OPENGL_API = 0x30A2
EGL_NONE = 0x3038
EGL_CONTEXT_MAJOR_VERSION, EGL_CONTEXT_MINOR_VERSION = 0x3098, 0x30FB
EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT = 0x30FD, 0x1
GL_VERTEX_SHADER, GL_FRAGMENT_SHADER = 0x8B31, 0x8B30
GL_COMPILE_STATUS, GL_LINK_STATUS = 0x8B81, 0x8B82
GL_ARRAY_BUFFER, GL_ELEMENT_ARRAY_BUFFER, GL_STATIC_DRAW = 0x8892, 0x8893, 0x88E4
GL_FLOAT, GL_UNSIGNED_INT, GL_UNSIGNED_BYTE, GL_TRIANGLES = 0x1406, 0x1405, 0x1401, 0x0004
GL_FRAMEBUFFER, GL_READ_FRAMEBUFFER, GL_DRAW_FRAMEBUFFER, GL_RENDERBUFFER = 0x8D40, 0x8CA8, 0x8CA9, 0x8D41
GL_RGBA8, GL_DEPTH_COMPONENT24, GL_RGBA = 0x8058, 0x81A6, 0x1908
GL_COLOR_ATTACHMENT0, GL_DEPTH_ATTACHMENT, GL_FRAMEBUFFER_COMPLETE = 0x8CE0, 0x8D00, 0x8CD5
GL_COLOR_BUFFER_BIT, GL_DEPTH_BUFFER_BIT, GL_DEPTH_TEST, GL_LINEAR = 0x4000, 0x100, 0x0B71, 0x2601
GL_CLIP_DISTANCE0, GL_PACK_ALIGNMENT, GL_RENDERER = 0x3000, 0x0D05, 0x1F01

VERTEX = """#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_projection;
uniform int u_cols, u_rows, u_K;
out vec3 v_normal;
out float gl_ClipDistance[4];
void main() {
    int v = gl_InstanceID, k = v % u_K;
    float a = 6.2831853071795864 * float(k) / float(u_K), c = cos(a), s = sin(a);
    vec3 p = vec3(c * a_position.x - s * a_position.y, s * a_position.x + c * a_position.y, a_position.z);
    v_normal = vec3(c * a_normal.x - s * a_normal.y, s * a_normal.x + c * a_normal.y, a_normal.z);
    vec4 clip = u_view_projection * vec4(p, 1.0);
    vec2 ndc = clip.xy / clip.w;
    gl_ClipDistance[0] = ndc.x + 1.0; gl_ClipDistance[1] = 1.0 - ndc.x;
    gl_ClipDistance[2] = ndc.y + 1.0; gl_ClipDistance[3] = 1.0 - ndc.y;
    int tx = v % u_cols, ty = v / u_cols;
    vec2 offset = vec2((2.0 * float(tx) + 1.0) / float(u_cols) - 1.0, (2.0 * float(ty) + 1.0) / float(u_rows) - 1.0);
    gl_Position = vec4((ndc / vec2(u_cols, u_rows) + offset) * clip.w, clip.z, clip.w);
}
"""
FRAGMENT = """#version 330 core
in vec3 v_normal;
out vec4 o_color;
void main() {
    float l = max(dot(normalize(v_normal), normalize(vec3(0.3, -0.5, 0.8))), 0.0);
    o_color = vec4(vec3(0.2 + 0.8 * l), 1.0);
}
"""


def view_projection(elevation: float, distance: float = 3.0, fov: float = 40.0) -> np.ndarray:
    """orbitnet's view-projection matrix (glm::perspective * glm::lookAt), column-major float32."""
    f = 1.0 / math.tan(math.radians(fov) / 2)
    near, far = max(0.01, distance - 1.05), distance + 1.05
    proj = np.array(
        [[f, 0, 0, 0], [0, f, 0, 0], [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]]
    )
    e = math.radians(elevation)
    eye = np.array([distance * math.cos(e), 0.0, distance * math.sin(e)])
    up = np.array([-math.sin(e), 0.0, math.cos(e)])
    fwd = -eye / np.linalg.norm(eye)
    side = np.cross(fwd, up)
    side /= np.linalg.norm(side)
    u = np.cross(side, fwd)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, u, -fwd
    view[:3, 3] = -view[:3, :3] @ eye
    return np.ascontiguousarray((proj @ view).T, np.float32)  # column-major for glUniformMatrix4fv


class BareGL:
    """One EGL surfaceless context drawing ``batch x K`` views of one mesh into a tiled atlas.

    Parameters
    ----------
    size : int
        Pixels of a view (square).
    supersample : int
        1, or 2 (the atlas drawn twice as large, box-filtered by one linear blit).
    """

    def __init__(self, size: int = 64, supersample: int = 1):
        if supersample not in (1, 2):
            raise ValueError(
                f"supersample must be 1 or 2 (one linear blit is a box filter only for 2), got {supersample}"
            )
        self.size, self.supersample = size, supersample
        egl = C.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = C.c_void_p
        egl.eglGetProcAddress.argtypes = [C.c_char_p]
        egl.eglGetPlatformDisplay.restype = C.c_void_p
        egl.eglGetPlatformDisplay.argtypes = [C.c_uint, C.c_void_p, C.c_void_p]
        egl.eglCreateContext.restype = C.c_void_p
        egl.eglCreateContext.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p, C.POINTER(C.c_int)]
        egl.eglMakeCurrent.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p]
        egl.eglInitialize.argtypes = [C.c_void_p, C.c_void_p, C.c_void_p]
        self._egl = egl
        self._display = egl.eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, None, None)
        if not self._display or not egl.eglInitialize(self._display, None, None):
            raise RuntimeError("bare GL: EGL surfaceless display unavailable")
        egl.eglBindAPI(EGL_OPENGL_API)
        attribs = [EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3]
        attribs += [EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE]
        self._context = egl.eglCreateContext(self._display, None, None, (C.c_int * len(attribs))(*attribs))
        if not self._context:
            raise RuntimeError(f"bare GL: eglCreateContext failed (0x{egl.eglGetError():x})")
        self.current()
        self._gl: dict = {}
        self.renderer = C.string_at(self._fn("glGetString", C.c_void_p, C.c_uint)(GL_RENDERER)).decode()
        self._program = self._link()
        self._fbo = self._fbo_small = 0
        self._atlas = (0, 0)
        self.triangles = 0

    # -- GL plumbing ---------------------------------------------------------------------------
    def current(self) -> None:
        """Make this context current on the calling thread (orbitnet makes its own current per call)."""
        if not self._egl.eglMakeCurrent(self._display, None, None, self._context):
            raise RuntimeError("bare GL: eglMakeCurrent failed")

    def _fn(self, name: str, restype, *argtypes):
        key = name
        if key not in self._gl:
            address = self._egl.eglGetProcAddress(name.encode())
            if not address:
                raise RuntimeError(f"bare GL: no {name}")
            self._gl[key] = C.CFUNCTYPE(restype, *argtypes)(address)
        return self._gl[key]

    def _call(self, name: str, *args):
        """A GL function of integer arguments (pointers as c_void_p), called once (set-up only)."""
        types = [C.c_void_p if isinstance(a, (C.Array, C.c_void_p)) or a is None else C.c_int for a in args]
        return self._fn(name, C.c_uint, *types)(*args)

    def _gen(self, name: str) -> int:
        out = C.c_uint(0)
        self._fn(name, None, C.c_int, C.POINTER(C.c_uint))(1, C.byref(out))
        return out.value

    def _shader(self, kind: int, source: str) -> int:
        shader = self._call("glCreateShader", kind)
        src = C.c_char_p(source.encode())
        self._fn("glShaderSource", None, C.c_uint, C.c_int, C.POINTER(C.c_char_p), C.c_void_p)(
            shader, 1, C.byref(src), None
        )
        self._call("glCompileShader", shader)
        ok = C.c_int(0)
        self._fn("glGetShaderiv", None, C.c_uint, C.c_uint, C.POINTER(C.c_int))(shader, GL_COMPILE_STATUS, C.byref(ok))
        if not ok.value:
            log = C.create_string_buffer(4096)
            self._fn("glGetShaderInfoLog", None, C.c_uint, C.c_int, C.c_void_p, C.c_char_p)(shader, 4096, None, log)
            raise RuntimeError(f"bare GL: shader failed to compile: {log.value.decode()}")
        return shader

    def _link(self) -> int:
        program = self._call("glCreateProgram")
        for kind, src in ((GL_VERTEX_SHADER, VERTEX), (GL_FRAGMENT_SHADER, FRAGMENT)):
            self._call("glAttachShader", program, self._shader(kind, src))
        self._call("glLinkProgram", program)
        ok = C.c_int(0)
        self._fn("glGetProgramiv", None, C.c_uint, C.c_uint, C.POINTER(C.c_int))(program, GL_LINK_STATUS, C.byref(ok))
        if not ok.value:
            raise RuntimeError("bare GL: program failed to link")
        self._call("glUseProgram", program)
        return program

    def _uniform(self, name: str) -> int:
        return self._fn("glGetUniformLocation", C.c_int, C.c_uint, C.c_char_p)(self._program, name.encode())

    # -- set-up --------------------------------------------------------------------------------
    def upload(self, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray) -> None:
        """The mesh, already in orbitnet's canonical frame (z up, front +x, unit bounding sphere)."""
        self.current()
        vertices = np.ascontiguousarray(np.concatenate([positions, normals], axis=1), np.float32)
        indices = np.ascontiguousarray(faces, np.uint32)
        self.index_count, self.triangles = indices.size, len(indices)
        self._call("glBindVertexArray", self._gen("glGenVertexArrays"))
        buffer_data = self._fn("glBufferData", None, C.c_uint, C.c_ssize_t, C.c_void_p, C.c_uint)
        for target, data in ((GL_ARRAY_BUFFER, vertices), (GL_ELEMENT_ARRAY_BUFFER, indices)):
            self._call("glBindBuffer", target, self._gen("glGenBuffers"))
            buffer_data(target, data.nbytes, data.ctypes.data, GL_STATIC_DRAW)
        pointer = self._fn("glVertexAttribPointer", None, C.c_uint, C.c_int, C.c_uint, C.c_ubyte, C.c_int, C.c_void_p)
        for location in (0, 1):
            pointer(location, 3, GL_FLOAT, 0, 24, 12 * location)
            self._call("glEnableVertexAttribArray", location)

    def _renderbuffer_fbo(self, width: int, height: int, depth: bool) -> int:
        fbo = self._gen("glGenFramebuffers")
        self._call("glBindFramebuffer", GL_FRAMEBUFFER, fbo)
        for fmt, attachment in ((GL_RGBA8, GL_COLOR_ATTACHMENT0), (GL_DEPTH_COMPONENT24, GL_DEPTH_ATTACHMENT))[
            : 2 if depth else 1
        ]:
            rb = self._gen("glGenRenderbuffers")
            self._call("glBindRenderbuffer", GL_RENDERBUFFER, rb)
            self._call("glRenderbufferStorage", GL_RENDERBUFFER, fmt, width, height)
            self._call("glFramebufferRenderbuffer", GL_FRAMEBUFFER, attachment, GL_RENDERBUFFER, rb)
        if self._call("glCheckFramebufferStatus", GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"bare GL: framebuffer {width}x{height} incomplete")
        return fbo

    def _prepare(self, batch: int, K: int, elevation: float) -> None:
        if self._atlas != (batch, K):
            s, ss = self.size, self.supersample
            self._fbo = self._renderbuffer_fbo(s * ss * K, s * ss * batch, True)
            self._fbo_small = self._renderbuffer_fbo(s * K, s * batch, False) if ss > 1 else 0
            self.pixels = np.empty((s * batch, s * K, 4), np.uint8)
            self._atlas = (batch, K)
            for i in range(4):
                self._call("glEnable", GL_CLIP_DISTANCE0 + i)
            self._call("glEnable", GL_DEPTH_TEST)
            self._call("glPixelStorei", GL_PACK_ALIGNMENT, 1)
            for name, value in (("u_cols", K), ("u_rows", batch), ("u_K", K)):
                self._call("glUniform1i", self._uniform(name), value)
        matrix = view_projection(elevation)
        self._fn("glUniformMatrix4fv", None, C.c_int, C.c_int, C.c_ubyte, C.c_void_p)(
            self._uniform("u_view_projection"), 1, 0, matrix.ctypes.data
        )
        f = self._fn
        self._draw = (
            f("glBindFramebuffer", None, C.c_uint, C.c_uint),
            f("glViewport", None, C.c_int, C.c_int, C.c_int, C.c_int),
            f("glClear", None, C.c_uint),
            f("glDrawElementsInstanced", None, C.c_uint, C.c_int, C.c_uint, C.c_void_p, C.c_int),
            f("glBlitFramebuffer", None, *[C.c_int] * 8, C.c_uint, C.c_uint),
            f("glReadPixels", None, C.c_int, C.c_int, C.c_int, C.c_int, C.c_uint, C.c_uint, C.c_void_p),
        )

    # -- the measured work ---------------------------------------------------------------------
    def render(self, batch: int, K: int, elevation: float) -> np.ndarray:
        """Draw ``batch x K`` views (the same mesh, azimuths k * 360 / K) and read the atlas back.

        Returns
        -------
        numpy.ndarray
            uint8 (size * batch, size * K, 4), rows bottom first; view (b, k) is tile (b, k).
        """
        self.current()
        self._prepare(batch, K, elevation)
        bind, viewport, clear, draw, blit, read = self._draw
        s, ss = self.size, self.supersample
        w, h = s * K, s * batch
        bind(GL_FRAMEBUFFER, self._fbo)
        viewport(0, 0, w * ss, h * ss)
        clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT)
        draw(GL_TRIANGLES, self.index_count, GL_UNSIGNED_INT, None, batch * K)
        if ss > 1:
            bind(GL_DRAW_FRAMEBUFFER, self._fbo_small)
            blit(0, 0, w * ss, h * ss, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_LINEAR)
            bind(GL_READ_FRAMEBUFFER, self._fbo_small)
        read(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, self.pixels.ctypes.data)
        return self.pixels

    def view(self, b: int, k: int) -> np.ndarray:
        """View (b, k) of the last :meth:`render`, (size, size, 4), top row first."""
        s = self.size
        return self.pixels[b * s : (b + 1) * s, k * s : (k + 1) * s][::-1]
