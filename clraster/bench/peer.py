"""The benchmark's peer: the same scene rendered by Mesa's llvmpipe through moderngl, as
an expert OpenGL programmer would write it.

- One program per scene variant, generated with the shading mode, the point and
  directional light counts, the specular model and the texture use as compile-time
  constants (`#define`s, as clraster's own kernels are built), so llvmpipe's JIT sees
  straight-line code with unrolled light loops and no dead branches.
- Smooth modes (Gouraud, Phong) draw indexed triangles from one shared vertex buffer
  (position, normal, texture coordinates where textured) and one index buffer; each
  mesh is a range of it, drawn with its material's uniforms. Flat shading needs a
  face's centroid and normal at every corner, so it alone draws three corners a face.
- Everything is uploaded once (geometry, textures with llvmpipe's own mip-maps and its
  trilinear or anisotropic sampling, lights, materials); a frame sets the camera
  uniforms, clears, draws, and reads colour and depth back into numpy.
- Per-pixel mappings have no GLSL version here: the peer is given per-vertex texture
  coordinates for them. Supersampling renders a larger frame and averages.

Needs moderngl and, from Debian, libegl1, libegl-mesa0 and libgl1-mesa-dri;
`LP_NUM_THREADS` (set before the first context) sets llvmpipe's threads.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..frame.vertex import light_rows
from ..modes import SHADINGS, SPECULARS
from ..scene.flatten import FlatScene, flatten
from ..scene.model import Camera, Scene
from ..scene.textures import as_rgba

INSTALL_HINT = ("install the peer with `pip install moderngl` and Debian's libegl1, "
                "libegl-mesa0 and libgl1-mesa-dri (apt-get install libegl1 libegl-mesa0 "
                "libgl1-mesa-dri)")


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


# The lighting model of kernels/lighting.h in GLSL; N_POINT, N_DIR, SPECULAR constant.
_LIGHTING = """
uniform vec3 eye;
uniform vec3 base;
uniform vec4 coeffs;            // ambient, diffuse, specular, shininess
#if N_LIGHTS > 0
uniform vec3 light_vec[N_LIGHTS];   // point lights: position; directional: unit, towards
uniform vec3 light_rgb[N_LIGHTS];
#endif

void light(vec3 p, vec3 n, out vec3 d, out vec3 s) {
    d = vec3(coeffs.x);
    s = vec3(0.0);
#if SPECULAR != SPEC_NONE
    vec3 v = normalize(eye - p);
#endif
#if N_LIGHTS > 0
    for (int i = 0; i < N_LIGHTS; ++i) {
        vec3 l = i < N_POINT ? normalize(light_vec[i] - p) : light_vec[i];
        float ndl = dot(n, l);
        if (ndl <= 0.0) continue;
        d += light_rgb[i] * (coeffs.y * ndl);
#if SPECULAR == SPEC_PHONG
        s += light_rgb[i] * (coeffs.z * pow(max(dot(2.0 * ndl * n - l, v), 0.0), coeffs.w));
#elif SPECULAR == SPEC_BLINN
        s += light_rgb[i] * (coeffs.z * pow(max(dot(n, normalize(l + v)), 0.0), coeffs.w));
#endif
    }
#endif
}
"""

_VERTEX = """
uniform mat4 view_proj;
in vec3 in_pos;
#if SHADING == SHADE_FLAT
in vec3 in_centroid;
in vec3 in_face_normal;
flat out vec3 f_d; flat out vec3 f_s;
#else
in vec3 in_normal;
#endif
#if SHADING == SHADE_GOURAUD
out vec3 v_front_d; out vec3 v_front_s; out vec3 v_back_d; out vec3 v_back_s;
#elif SHADING == SHADE_PHONG
out vec3 v_pos; out vec3 v_normal;
#endif
#ifdef TEXTURED
in vec2 in_uv;
out vec2 v_uv;
#endif

void main() {
    gl_Position = view_proj * vec4(in_pos, 1.0);
#ifdef TEXTURED
    v_uv = in_uv;
#endif
#if SHADING == SHADE_FLAT
    vec3 n = dot(in_face_normal, eye - in_centroid) < 0.0 ? -in_face_normal : in_face_normal;
    light(in_centroid, n, f_d, f_s);
    f_d *= base;
#elif SHADING == SHADE_GOURAUD
    light(in_pos, in_normal, v_front_d, v_front_s);
    light(in_pos, -in_normal, v_back_d, v_back_s);
    v_front_d *= base;
    v_back_d *= base;
#else
    v_pos = in_pos;
    v_normal = in_normal;
#endif
}
"""

_FRAGMENT = """
#if SHADING == SHADE_FLAT
flat in vec3 f_d; flat in vec3 f_s;
#elif SHADING == SHADE_GOURAUD
in vec3 v_front_d; in vec3 v_front_s; in vec3 v_back_d; in vec3 v_back_s;
#else
in vec3 v_pos; in vec3 v_normal;
#endif
#ifdef TEXTURED
uniform sampler2D tex;
in vec2 v_uv;
#endif
layout(location = 0) out vec4 color;
#ifdef BLENDED
uniform float opacity;
#endif
#ifdef NORMAL_OUT
layout(location = 1) out vec4 normal_out;   // the shading normal, a second target
#endif

void main() {
#ifdef TEXTURED
    vec3 albedo = texture(tex, v_uv).rgb;
#else
    const vec3 albedo = vec3(1.0);
#endif
#if SHADING == SHADE_FLAT
    vec3 c = albedo * f_d + f_s;
#elif SHADING == SHADE_GOURAUD
    vec3 c = gl_FrontFacing ? albedo * v_front_d + v_front_s : albedo * v_back_d + v_back_s;
#else
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 d, s;
    light(v_pos, n, d, s);
    vec3 c = albedo * base * d + s;
#ifdef NORMAL_OUT
    normal_out = vec4(n, 0.0);
#endif
#endif
#ifdef BLENDED
    // transparency: premultiplied, blended ONE, ONE_MINUS_SRC_ALPHA (opacity 1: opaque)
#ifdef TEXTURED
    float a = opacity * texture(tex, v_uv).a;
#else
    float a = opacity;
#endif
    color = vec4(c * a, a);
#else
    color = vec4(c, 1.0);
#endif
}
"""


def program_source(*, shading: str, n_point: int, n_dir: int, specular: str,
                   textured: bool, normals: bool = False, blended: bool = False
                   ) -> tuple[str, str]:
    """The vertex and fragment shaders of one scene variant (`normals`: Phong shading
    also writes its normal to a second colour target; `blended`: an `opacity` uniform,
    times the texture's alpha, makes premultiplied colour for blending)."""
    if normals and shading != "phong":
        raise ValueError("the peer writes normals in Phong shading only")
    defines = [f"#define SHADE_{name.upper()} {i}" for i, name in enumerate(SHADINGS)]
    defines += [f"#define SPEC_{name.upper()} {i}" for i, name in enumerate(SPECULARS)]
    defines += [f"#define SHADING {SHADINGS.index(shading)}",
                f"#define SPECULAR {SPECULARS.index(specular)}",
                f"#define N_POINT {n_point}", f"#define N_LIGHTS {n_point + n_dir}"]
    if textured:
        defines.append("#define TEXTURED")
    if normals:
        defines.append("#define NORMAL_OUT")
    if blended:
        defines.append("#define BLENDED")
    head = "#version 330\n" + "\n".join(defines) + "\n" + _LIGHTING
    return head + _VERTEX, head + _FRAGMENT


def _vertex_data(flat: FlatScene, shading: str, textured: bool
                 ) -> tuple[np.ndarray, list[str], np.ndarray | None]:
    """Interleaved float32 vertex rows, their attribute names, and the index buffer
    (None for flat shading, which draws three corners a face)."""
    if shading == "flat":
        corner = flat.faces.reshape(-1)
        columns = [flat.positions[corner], np.repeat(flat.face_centroids, 3, axis=0),
                   np.repeat(flat.face_normals, 3, axis=0)]
        names = ["in_pos", "in_centroid", "in_face_normal"]
        if textured:
            columns.append(flat.uv[corner])
            names.append("in_uv")
        return np.hstack(columns).astype("f4"), names, None
    columns, names = [flat.positions, flat.normals], ["in_pos", "in_normal"]
    if textured:
        columns.append(flat.uv)
        names.append("in_uv")
    return np.hstack(columns).astype("f4"), names, flat.faces.astype("u4")


class LlvmpipeRenderer:
    """One scene on llvmpipe. Geometry, textures and shaders are uploaded once; each
    `render` sets the camera, draws, and reads colour and depth (and with `normals`,
    Phong shading's normals from a second target) back into numpy. `samples`: GL's
    multisampling (llvmpipe has 4x), resolved before the read-back."""

    def __init__(self, gl, scene: Scene, *, resolution: tuple[int, int], shading: str,
                 spp: int = 1, cull: str = "none", specular_model: str = "phong",
                 filter: str = "trilinear", max_aniso: float = 16.0,
                 normals: bool = False, samples: int = 1) -> None:
        import moderngl

        if samples > 1 and (normals or spp > 1):
            raise ValueError("samples: multisampling without normals or spp")
        if samples > gl.max_samples:
            raise ValueError(f"samples: {samples}, llvmpipe takes at most {gl.max_samples}")

        self.gl, self.scene = gl, scene
        self.height, self.width = resolution
        self.factor = math.isqrt(spp)
        self.cull = cull
        textured = any(m.material.texture is not None for m in scene.meshes)
        flat = flatten(_per_vertex_mappings(scene), normals=shading != "flat", uv=textured)
        specular_used = any(m.material.specular > 0 for m in scene.meshes) and any(
            light.intensity > 0 for light in scene.lights)
        n_point = sum(light.kind == "point" for light in scene.lights)
        # transparency as a GL program draws it: the opaque meshes, then the blended
        # ones sorted back to front by their centres, blended, not writing depth
        self.blended = [m.material.alpha_mode == "blend" for m in scene.meshes]
        vertex, fragment = program_source(
            shading=shading, n_point=n_point, n_dir=len(scene.lights) - n_point,
            specular=specular_model if specular_used else "none", textured=textured,
            normals=normals, blended=any(self.blended))
        self.normals = normals
        self.program = gl.program(vertex_shader=vertex, fragment_shader=fragment)
        if "light_vec" in self.program:
            rows = light_rows(scene)
            self.program["light_vec"].write(np.ascontiguousarray(rows[0::2, :3]).tobytes())
            self.program["light_rgb"].write(np.ascontiguousarray(rows[1::2, :3]).tobytes())
        data, names, index = _vertex_data(flat, shading, textured)
        self.indexed = index is not None
        self.vertex_count = len(data)
        self._buffers = [gl.buffer(data.tobytes())]
        if self.indexed:
            self._buffers.append(gl.buffer(index.tobytes()))
        layout = " ".join(f"{3 if n != 'in_uv' else 2}f" for n in names)
        self.vao = gl.vertex_array(self.program, [(self._buffers[0], layout, *names)],
                                   index_buffer=self._buffers[1] if self.indexed else None,
                                   index_element_size=4)
        # Each mesh is a contiguous range of faces (flatten keeps meshes in order).
        first = np.searchsorted(flat.face_mesh, np.arange(len(scene.meshes) + 1))
        self.centres = [flat.positions[flat.faces[first[i]:first[i + 1]].reshape(-1)].mean(
            axis=0) if first[i + 1] > first[i] else np.zeros(3)
            for i in range(len(scene.meshes))]
        # In a textured program an untextured mesh samples a white texel.
        white = _white(gl) if textured else None
        self.draws = [(mesh.material, 3 * int(first[i]), 3 * int(first[i + 1] - first[i]),
                       _texture(gl, moderngl, mesh.material.texture, filter, max_aniso)
                       if mesh.material.texture is not None else white)
                      for i, mesh in enumerate(scene.meshes)]
        h, w = self.height * self.factor, self.width * self.factor
        targets = [gl.renderbuffer((w, h), 4, dtype="f4") for _ in range(1 + normals)]
        self.fbo = gl.framebuffer(color_attachments=targets,
                                  depth_attachment=gl.depth_renderbuffer((w, h)))
        # Multisampling (GL's own, at llvmpipe's sample positions): drawn into
        # multisampled buffers, resolved into self.fbo by a blit before the read-back.
        self.msaa_fbo = gl.framebuffer(
            color_attachments=[gl.renderbuffer((w, h), 4, samples=samples, dtype="f4")],
            depth_attachment=gl.depth_renderbuffer((w, h), samples=samples)) \
            if samples > 1 else None

    def render(self, camera: Camera | None = None) -> np.ndarray:
        """One frame seen by `camera` (None: the scene's): (H, W, 4) float32 linear,
        premultiplied, row 0 at the top. The depth buffer is read back too
        (`self.depth`), as clraster returns it, and the normals (`self.normal`)."""
        import moderngl

        gl = self.gl
        scene = self.scene
        camera = camera or scene.camera
        vp = camera.view_proj((self.height, self.width)).astype("f4")
        self.program["view_proj"].write(vp.T.tobytes())  # GLSL matrices are column-major
        if "eye" in self.program:
            self.program["eye"].value = tuple(camera.eye)
        (self.msaa_fbo or self.fbo).use()
        gl.enable(moderngl.DEPTH_TEST)
        if self.cull == "none":
            gl.disable(moderngl.CULL_FACE)
        else:
            gl.enable(moderngl.CULL_FACE)
            gl.cull_face = self.cull
        gl.clear(*scene.background, depth=1.0)
        eye = np.asarray(camera.eye)
        opaque = [i for i, b in enumerate(self.blended) if not b]
        blended = sorted((i for i, b in enumerate(self.blended) if b),
                         key=lambda i: -np.linalg.norm(self.centres[i] - eye))
        for i in opaque + blended:
            material, first, count, texture = self.draws[i]
            if count == 0:
                continue
            if i == (blended[0] if blended else None):
                gl.enable(moderngl.BLEND)
                gl.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
                gl.depth_mask = False
            for name, value in (("base", tuple(material.base_color)),
                                ("coeffs", (material.ambient, material.diffuse,
                                            material.specular, material.shininess)),
                                ("opacity", material.opacity if self.blended[i] else 1.0)):
                if name in self.program:
                    self.program[name].value = value
            if texture is not None:
                texture.use(0)
            self.vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        if blended:
            gl.disable(moderngl.BLEND)
            gl.depth_mask = True
        if self.msaa_fbo is not None:
            gl.copy_framebuffer(self.fbo, self.msaa_fbo)  # the resolve (depth copied too)
        h, w = self.height * self.factor, self.width * self.factor
        color = np.frombuffer(self.fbo.read(components=4, dtype="f4"), np.float32)
        self.depth = np.frombuffer(self.fbo.read(attachment=-1, components=1, dtype="f4"),
                                   np.float32).reshape(h, w)[::-1]
        if self.normals:
            self.normal = np.frombuffer(self.fbo.read(attachment=1, components=3, dtype="f4"),
                                        np.float32).reshape(h, w, 3)[::-1]
        image = color.reshape(h, w, 4)[::-1]
        if self.factor > 1:
            f = self.factor
            image = image.reshape(self.height, f, self.width, f, 4).mean(axis=(1, 3))
        return np.ascontiguousarray(image)

    def release(self) -> None:
        for texture in {id(d[3]): d[3] for d in self.draws if d[3] is not None}.values():
            texture.release()
        self.vao.release()
        for buffer in self._buffers:
            buffer.release()
        self.fbo.release()
        if self.msaa_fbo is not None:
            self.msaa_fbo.release()
        self.program.release()


def _per_vertex_mappings(scene: Scene) -> Scene:
    """The scene with per-pixel mappings made per-vertex (the peer has no GLSL version)."""
    meshes = []
    for m in scene.meshes:
        mapping = m.material.mapping
        if mapping is not None and mapping.per_pixel:
            m = dataclasses.replace(m, material=dataclasses.replace(
                m.material, mapping=dataclasses.replace(mapping, per_pixel=False)))
        meshes.append(m)
    return dataclasses.replace(scene, meshes=tuple(meshes))


def _white(gl):
    return gl.texture((1, 1), 4, np.ones(4, np.float32).tobytes(), dtype="f4")


def _texture(gl, moderngl, texture, filter: str, max_aniso: float):
    """A texture with llvmpipe's own mip-maps and the filter closest to `filter`."""
    level0 = texture.levels[0]
    rgba = as_rgba(level0.reshape(-1, level0.shape[2]))
    tex = gl.texture(level0.shape[1::-1], 4, rgba.tobytes(), dtype="f4")
    tex.build_mipmaps()
    nearest = filter in ("nearest", "nearest_mip")
    mips = filter in ("nearest_mip", "bilinear_mip", "trilinear", "aniso")
    minify = {("nearest", False): moderngl.NEAREST, ("linear", False): moderngl.LINEAR,
              ("nearest", True): moderngl.NEAREST_MIPMAP_NEAREST,
              ("linear", True): moderngl.LINEAR_MIPMAP_LINEAR if filter in (
                  "trilinear", "aniso") else moderngl.LINEAR_MIPMAP_NEAREST}
    tex.filter = (minify[("nearest" if nearest else "linear", mips)],
                  moderngl.NEAREST if nearest else moderngl.LINEAR)
    tex.anisotropy = max_aniso if filter == "aniso" else 1.0
    # moderngl offers repeat or clamp per axis: "mirror" is clamped here.
    tex.repeat_x = texture.wrap[0] == "repeat"
    tex.repeat_y = texture.wrap[1] == "repeat"
    return tex
