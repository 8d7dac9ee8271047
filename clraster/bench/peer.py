"""The benchmark's peer: the same scene rendered by Mesa's llvmpipe through moderngl.

Same resolution, camera, lights, materials and shading model as clraster: Phong is a
fragment shader, Gouraud lights in the vertex shader, flat lights each face at its
centroid (`flat` outputs); textures use llvmpipe's own mip-maps with its trilinear or
anisotropic sampling. Per-pixel mappings have no GLSL version here: the peer is
given per-vertex texture coordinates for them. Supersampling renders a larger frame
and averages, as clraster does.

Needs moderngl and, from Debian, libegl1, libegl-mesa0 and libgl1-mesa-dri;
`LP_NUM_THREADS` (set before the first context) sets llvmpipe's threads.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..frame.vertex import light_rows
from ..modes import SHADINGS, SPECULARS
from ..scene.flatten import flatten
from ..scene.model import Scene
from ..scene.textures import as_rgba

INSTALL_HINT = ("install the peer with `pip install moderngl` and Debian's libegl1, "
                "libegl-mesa0 and libgl1-mesa-dri (apt-get install libegl1 libegl-mesa0 "
                "libgl1-mesa-dri)")
MAX_LIGHTS = 8


class PeerUnavailable(RuntimeError):
    """llvmpipe cannot be reached; the message says why and how to install it."""


def open_llvmpipe():
    """A headless moderngl context on llvmpipe, or PeerUnavailable saying why."""
    try:
        import moderngl
    except ImportError as exc:
        raise PeerUnavailable(f"moderngl is not installed; {INSTALL_HINT}") from exc
    try:
        gl = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # EGL or Mesa missing: moderngl raises plain Exceptions
        raise PeerUnavailable(f"no EGL/Mesa context ({exc}); {INSTALL_HINT}") from exc
    renderer = gl.info.get("GL_RENDERER", "")
    if "llvmpipe" not in renderer.lower():
        gl.release()
        raise PeerUnavailable(f"the EGL context is '{renderer}', not llvmpipe; {INSTALL_HINT}")
    return gl


# The lighting model of kernels/lighting.h in GLSL, shared by both shaders.
_LIGHTING = """
uniform vec3 eye;
uniform int shading;            // 0 flat, 1 Gouraud, 2 Phong
uniform int specular_model;     // 0 none, 1 Phong, 2 Blinn-Phong
uniform int n_point;
uniform int n_lights;
uniform vec4 light_vec[8];
uniform vec3 light_rgb[8];
uniform vec3 base;
uniform vec4 coeffs;            // ambient, diffuse, specular, shininess

void light(vec3 p, vec3 n, out vec3 d, out vec3 s) {
    d = vec3(coeffs.x);
    s = vec3(0.0);
    vec3 v = normalize(eye - p);
    for (int i = 0; i < n_lights; ++i) {
        vec3 l = i < n_point ? normalize(light_vec[i].xyz - p) : light_vec[i].xyz;
        float ndl = dot(n, l);
        if (ndl <= 0.0) continue;
        d += light_rgb[i] * coeffs.y * ndl;
        float x = specular_model == 1 ? max(dot(2.0 * ndl * n - l, v), 0.0)
                                      : max(dot(n, normalize(l + v)), 0.0);
        if (specular_model != 0) s += light_rgb[i] * coeffs.z * pow(x, coeffs.w);
    }
}

"""

_VERTEX = """
#version 330
uniform mat4 view_proj;
""" + _LIGHTING + """
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_light_pos;           // flat: the face centroid; else the vertex
in vec3 in_light_normal;        // flat: the face normal; else the vertex normal
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_front_d; out vec3 v_front_s; out vec3 v_back_d; out vec3 v_back_s;
flat out vec3 f_d; flat out vec3 f_s;

void main() {
    gl_Position = view_proj * vec4(in_pos, 1.0);
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    if (shading == 0) {
        vec3 n = in_light_normal;
        if (dot(n, eye - in_light_pos) < 0.0) n = -n;
        light(in_light_pos, n, f_d, f_s);
        f_d *= base;
    } else if (shading == 1) {
        light(in_pos, in_normal, v_front_d, v_front_s);
        light(in_pos, -in_normal, v_back_d, v_back_s);
        v_front_d *= base;
        v_back_d *= base;
    }
}
"""

_FRAGMENT = """
#version 330
""" + _LIGHTING + """
uniform int textured;
uniform sampler2D tex;
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_front_d; in vec3 v_front_s; in vec3 v_back_d; in vec3 v_back_s;
flat in vec3 f_d; flat in vec3 f_s;
out vec4 colour;

void main() {
    vec3 albedo = textured != 0 ? texture(tex, v_uv).rgb : vec3(1.0);
    vec3 c;
    if (shading == 0) {
        c = albedo * f_d + f_s;
    } else if (shading == 1) {
        c = gl_FrontFacing ? albedo * v_front_d + v_front_s : albedo * v_back_d + v_back_s;
    } else {
        vec3 n = normalize(v_normal);
        if (!gl_FrontFacing) n = -n;
        vec3 d, s;
        light(v_pos, n, d, s);
        c = albedo * base * d + s;
    }
    colour = vec4(c, 1.0);
}
"""

class LlvmpipeRenderer:
    """One scene on llvmpipe. Geometry, textures and shaders are uploaded once; each
    `render` sets the camera, draws, and reads the frame back into numpy."""

    def __init__(self, gl, scene: Scene, *, resolution: tuple[int, int], shading: str,
                 spp: int = 1, cull: str = "none", specular_model: str = "phong",
                 filter: str = "trilinear", max_aniso: float = 16.0) -> None:
        import moderngl

        if len(scene.lights) > MAX_LIGHTS:
            raise ValueError(f"peer: at most {MAX_LIGHTS} lights, the scene has "
                             f"{len(scene.lights)}")
        self.gl, self.scene = gl, scene
        self.height, self.width = resolution
        self.factor = math.isqrt(spp)
        self.cull, self.shading = cull, shading
        # Per-pixel mappings become per-vertex ones for the peer (no GLSL version).
        meshes = []
        for m in scene.meshes:
            mapping = m.material.mapping
            if mapping is not None and mapping.per_pixel:
                mapping = dataclasses.replace(mapping, per_pixel=False)
            meshes.append(dataclasses.replace(m, material=dataclasses.replace(
                m.material, mapping=mapping)))
        self.scene_for_arrays = dataclasses.replace(scene, meshes=tuple(meshes))
        textured = any(m.material.texture is not None for m in scene.meshes)
        arrays = flatten(self.scene_for_arrays, normals=True, uv=textured)
        specular_used = any(m.material.specular > 0 for m in scene.meshes) and any(
            light.intensity > 0 for light in scene.lights)
        self.program = gl.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        rows = light_rows(scene)
        n_lights = len(scene.lights)
        self._set("n_lights", n_lights)
        self._set("n_point", sum(light.kind == "point" for light in scene.lights))
        self._set("specular_model",
                  SPECULARS.index(specular_model if specular_used else "none"))
        self._set("shading", SHADINGS.index(shading))
        if n_lights:
            vec = np.zeros((MAX_LIGHTS, 4), np.float32)
            rgb = np.zeros((MAX_LIGHTS, 3), np.float32)
            vec[:n_lights] = rows[0::2]
            rgb[:n_lights] = rows[1::2, :3]
            self.program["light_vec"].write(vec.tobytes())
            self.program["light_rgb"].write(rgb.tobytes())
        self.draws = []
        for i, mesh in enumerate(scene.meshes):
            in_mesh = arrays.face_mesh == i
            faces = arrays.faces[in_mesh]
            corner = faces.reshape(-1)
            p = arrays.positions[corner]
            n = arrays.normals[corner]
            uv = arrays.uv[corner] if arrays.uv is not None else np.zeros((len(corner), 2))
            fn = arrays.face_normals[in_mesh]
            light_p = np.repeat(arrays.face_centroids[in_mesh], 3, axis=0) \
                if shading == "flat" else p
            light_n = np.repeat(fn, 3, axis=0) if shading == "flat" else n
            data = np.hstack([p, n, uv, light_p, light_n]).astype("f4")
            vbo = gl.buffer(data.tobytes())
            vao = gl.vertex_array(self.program, [(vbo, "3f 3f 2f 3f 3f", "in_pos", "in_normal",
                                                  "in_uv", "in_light_pos", "in_light_normal")])
            texture = None
            material = mesh.material
            if material.texture is not None:
                level0 = material.texture.levels[0]
                rgba = as_rgba(level0.reshape(-1, level0.shape[2]))
                texture = gl.texture(level0.shape[1::-1], 4, rgba.tobytes(), dtype="f4")
                texture.build_mipmaps()
                nearest = filter in ("nearest", "nearest_mip")
                mips = filter in ("nearest_mip", "bilinear_mip", "trilinear", "aniso")
                minf = {("nearest", False): moderngl.NEAREST, ("linear", False): moderngl.LINEAR,
                        ("nearest", True): moderngl.NEAREST_MIPMAP_NEAREST,
                        ("linear", True): moderngl.LINEAR_MIPMAP_LINEAR if filter in (
                            "trilinear", "aniso") else moderngl.LINEAR_MIPMAP_NEAREST}
                texture.filter = (minf[("nearest" if nearest else "linear", mips)],
                                  moderngl.NEAREST if nearest else moderngl.LINEAR)
                texture.anisotropy = max_aniso if filter == "aniso" else 1.0
                # moderngl offers repeat or clamp per axis: "mirror" is clamped here.
                wrap_s, wrap_t = material.texture.wrap
                texture.repeat_x = wrap_s == "repeat"
                texture.repeat_y = wrap_t == "repeat"
            self.draws.append((vao, material, texture))
        h, w = self.height * self.factor, self.width * self.factor
        self.fbo = gl.framebuffer(color_attachments=[gl.renderbuffer((w, h), 4, dtype="f4")],
                                  depth_attachment=gl.depth_renderbuffer((w, h)))

    def _set(self, name, value):
        if name in self.program:
            self.program[name].value = value

    def render(self) -> np.ndarray:
        """One frame: (H, W, 4) float32 linear, premultiplied, row 0 at the top."""
        import moderngl

        gl = self.gl
        scene = self.scene
        vp = scene.camera.view_proj(self.width / self.height).astype("f4")
        self.program["view_proj"].write(vp.T.tobytes())  # GLSL matrices are column-major
        self._set("eye", tuple(scene.camera.eye))
        self.fbo.use()
        gl.enable(moderngl.DEPTH_TEST)
        if self.cull == "none":
            gl.disable(moderngl.CULL_FACE)
        else:
            gl.enable(moderngl.CULL_FACE)
            gl.cull_face = self.cull
        gl.clear(*scene.background, depth=1.0)
        for vao, material, texture in self.draws:
            self._set("base", tuple(material.base_color))
            self._set("coeffs", (material.ambient, material.diffuse, material.specular,
                                 material.shininess))
            self._set("textured", int(texture is not None))
            if texture is not None:
                texture.use(0)
                self._set("tex", 0)
            vao.render(moderngl.TRIANGLES)
        h, w = self.height * self.factor, self.width * self.factor
        data = np.frombuffer(self.fbo.read(components=4, dtype="f4"), np.float32)
        image = data.reshape(h, w, 4)[::-1]
        if self.factor > 1:
            f = self.factor
            image = image.reshape(self.height, f, self.width, f, 4).mean(axis=(1, 3))
        return np.ascontiguousarray(image)

    def release(self) -> None:
        for vao, _, texture in self.draws:
            vao.release()
            if texture is not None:
                texture.release()
        self.fbo.release()
        self.program.release()
