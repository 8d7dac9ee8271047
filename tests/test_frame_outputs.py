"""Output channels (render's `outputs`) against closed forms, the host mapping and the
raster alone; only what is asked is computed; EXR, PNG pictures and the CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import away_from_edges

import clraster as cr
from clraster import io
from clraster.cli import main
from clraster.frame.vertex import to_clip
from clraster.scene.mapping import map_points

ALL = ("color", "depth", "tri_id", "mesh_id", "normal", "position", "uv", "bary",
       "view_depth")


@pytest.fixture(params=["vector", "one-pixel"])
def form_ctx(request, ctx, scalar_ctx) -> cr.Context:
    """Each test that takes it runs with both forms of the output kernel: VW pixels a
    work-item (a CPU's) and one (a GPU's, or a CPU context without vectors)."""
    return ctx if request.param == "vector" else scalar_ctx


def sphere_scene(shading: str = "phong") -> cr.Scene:
    mesh = cr.Mesh(cr.meshes.icosphere(4), cr.Material(base_color=(0.7, 0.5, 0.3)))
    return cr.Scene((mesh,), camera=cr.Camera(eye=(0.4, 0.8, 3.5), fov_y=40))


def pixel_centres(resolution) -> np.ndarray:
    h, w = resolution
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return np.stack([x, y], -1)


def test_sphere_positions_lie_on_their_pixels_rays_and_normals_point_out(form_ctx):
    resolution = (72, 96)
    scene = sphere_scene()
    frame = cr.render(form_ctx, scene, resolution=resolution, outputs=ALL)
    hit = frame.tri_id >= 0
    assert hit.sum() > 1000 and (frame.mesh_id[hit] == 0).all()
    assert (frame.mesh_id[~hit] == -1).all() and (frame.normal[~hit] == 0).all()
    position = frame.position[hit].astype(np.float64)
    # Each position projects back onto its own pixel centre, up to the raster's vertex
    # snapping (half of its 1/256 px step, 0.002 px) and float32 interpolation.
    clip = to_clip(position, scene.camera.view_proj(resolution))
    ndc = clip[:, :2] / clip[:, 3:]
    h, w = resolution
    px = np.column_stack([(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h])
    assert np.abs(px - pixel_centres(resolution)[hit]).max() < 2.5e-3
    # On the unit sphere: a subdivision-4 icosphere's flat faces sag inside it by at
    # most 1 - cos(0.05) = 1.25e-3 (0.05 rad: the circumradius of its largest face).
    radius = np.linalg.norm(position, axis=1)
    assert radius.max() < 1 + 1e-5 and radius.min() > 1 - 1.5e-3
    normal = frame.normal[hit].astype(np.float64)
    assert np.allclose(np.linalg.norm(normal, axis=1), 1, atol=1e-5)
    # interpolated vertex normals of a sphere: within 0.5 degrees of the radial direction
    assert (np.sum(normal * position / radius[:, None], axis=1) > np.cos(np.radians(0.5))).all()
    # view depth: the distance along the view axis, in closed form from the positions
    eye, target = np.array(scene.camera.eye), np.array(scene.camera.target)
    axis = (target - eye) / np.linalg.norm(target - eye)
    assert np.allclose(frame.view_depth[hit], (position - eye) @ axis, rtol=1e-5)
    assert np.isinf(frame.view_depth[~hit]).all()


def test_flat_shading_normals_are_face_normals_towards_the_camera(form_ctx):
    scene = sphere_scene()
    frame = cr.render(form_ctx, scene, resolution=(48, 64), shading="flat",
                      outputs=("tri_id", "normal"))
    hit = frame.tri_id >= 0
    v, f = scene.meshes[0].data.vertices, scene.meshes[0].data.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    assert np.allclose(frame.normal[hit], fn[frame.tri_id[hit]], atol=1e-5)


def test_plane_depth_and_view_depth_in_closed_form(form_ctx):
    # A plane facing the camera 4 units away: every covered pixel is 4 units deep.
    plane = cr.Mesh(cr.meshes.plane((4.0, 4.0)), transform=np.array(
        [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]]))  # y-up to z-facing
    camera = cr.Camera(eye=(0, 0, 4), near=0.5, far=20)
    frame = cr.render(form_ctx, cr.Scene((plane,), camera=camera), resolution=(40, 40),
                      outputs=("depth", "view_depth", "uv"))
    hit = np.isfinite(frame.view_depth)
    assert hit.sum() > 400
    assert np.allclose(frame.view_depth[hit], 4.0, rtol=1e-6)
    n, f = 0.5, 20.0  # OpenGL depth of 4 units, mapped to [0, 1]
    ndc_z = (f + n) / (f - n) - 2 * f * n / ((f - n) * 4.0)
    assert np.allclose(frame.depth[hit], (ndc_z + 1) / 2, atol=1e-6)
    # The plane's own texture coordinates, though nothing is textured: s runs along x.
    s = frame.uv[hit][:, 0]
    assert s.min() >= 0 and s.max() <= 1 and np.ptp(s) > 0.5


def test_uv_is_what_the_shader_used_after_a_per_pixel_mapping(form_ctx):
    scene = cr.load_scene("configs/scenes/mapped_shapes.toml")
    frame = cr.render(form_ctx, scene, resolution=(90, 160),
                      outputs=("tri_id", "mesh_id", "position", "normal", "uv"))
    checked = 0
    for i, mesh in enumerate(scene.meshes):
        mapping = mesh.material.mapping
        sel = (frame.mesh_id == i) & away_from_edges(frame.tri_id)
        if mapping is None or not mapping.per_pixel or not sel.any():
            continue
        inv = np.linalg.inv(mesh.transform)
        obj_p = frame.position[sel] @ inv[:3, :3].T + inv[:3, 3]
        # The kernel maps the interpolated object-space normal; on these smooth
        # primitives it is the shading normal brought back to object space.
        obj_n = frame.normal[sel] @ mesh.transform[:3, :3]  # normals map by M^-T
        obj_n /= np.linalg.norm(obj_n, axis=1, keepdims=True)
        expected = map_points(mapping, obj_p, obj_n, eye=mesh.to_object(scene.camera.eye))
        # s wraps at the seam: compare on the circle; 2e-3 is float32 kernels against
        # float64 through the same formulas.
        ds = np.abs(frame.uv[sel] - expected)
        ds[:, 0] = np.minimum(ds[:, 0], 1 - ds[:, 0])
        assert np.percentile(ds, 99) < 2e-3, (mesh.name, ds.max())
        checked += 1
    assert checked >= 1


def test_bary_and_ids_are_the_rasterizers(ctx):
    scene = sphere_scene()
    resolution = (40, 56)
    frame = cr.render(ctx, scene, resolution=resolution, outputs=("tri_id", "bary", "depth"))
    clip = to_clip(scene.meshes[0].data.vertices, scene.camera.view_proj(resolution))
    frags = cr.rasterize(ctx, clip.astype(np.float32), scene.meshes[0].data.faces, resolution)
    assert np.array_equal(frame.tri_id, frags.tri_id)
    # render rasterizes float64 clip coordinates, this call float32 ones: one float32
    # rounding step (1.2e-7) apart
    assert np.allclose(frame.bary, frags.bary, atol=5e-7)
    hit = frame.tri_id >= 0
    assert np.allclose(frame.depth[hit], frags.depth[hit], atol=5e-7)


def test_only_what_is_asked_is_computed(ctx):
    scene = sphere_scene()
    full = cr.render(ctx, scene, resolution=(32, 48))
    depth_only = cr.render(ctx, scene, resolution=(32, 48), outputs=("depth",))
    assert set(depth_only.outputs) == {"depth"} and depth_only.color is None
    assert depth_only.tri_id is None and "shade" not in depth_only.timings
    assert not depth_only.variant.shaded and not depth_only.variant.needs_normals
    assert np.array_equal(depth_only.depth, full.depth)
    assert set(full.outputs) == {"color", "depth", "tri_id"}


def test_supersampled_channels_are_the_centre_samples(form_ctx):
    """At 9 spp the centre sample sits on the pixel centre: the channels match a 1-spp
    frame's except where snapping at 3x resolution moves an edge across a centre."""
    mesh = cr.Mesh(cr.meshes.icosphere(1))  # faces of many pixels each
    scene = cr.Scene((mesh,), camera=sphere_scene().camera)
    one = cr.render(form_ctx, scene, resolution=(30, 40), outputs=ALL)
    nine = cr.render(form_ctx, scene, resolution=(30, 40), spp=9, outputs=ALL)
    inside = away_from_edges(one.tri_id)
    same = inside & (one.tri_id == nine.tri_id)
    assert same.sum() > 0.99 * inside.sum()
    for name in ("normal", "position", "view_depth", "mesh_id"):
        a, b = one.outputs[name][same], nine.outputs[name][same]
        finite = np.isfinite(a)
        # Vertices snap to 1/256 of a sample, so the 9-spp frame's triangles sit up to
        # half of 1/256 px off the 1-spp frame's: at about 0.085 world units per pixel
        # here that moves a surface point by 1.7e-4.
        assert np.allclose(a[finite], b[finite], atol=3e-4), name
    assert np.abs(nine.color - one.color).max() > 0  # colour is the 9-sample mean


@pytest.mark.parametrize("spp", [1, 4])
def test_both_forms_of_the_output_kernel_agree(ctx, scalar_ctx, spp):
    """The vector form against the one-pixel form on every channel, at a size whose pixel
    count is no multiple of any lane width (a last, partial vector) and with the centre
    samples gathered (spp 4); empty pixels take the documented values in both."""
    scene = cr.load_scene("configs/scenes/mapped_shapes.toml")  # per-pixel mappings too
    a, b = (cr.render(c, scene, resolution=(37, 61), spp=spp, outputs=ALL)
            for c in (ctx, scalar_ctx))
    assert a.variant.vector_width == ctx.policy.vector_width and b.variant.vector_width == 1
    hit = a.tri_id >= 0
    assert hit.sum() > 500 and not hit.all()
    for name in ALL[1:]:
        # one body compiled at two widths: the same arithmetic, but the compiler may fuse
        # a multiply-add in one and not the other (float32: a few units of 1e-7)
        assert np.allclose(a.outputs[name], b.outputs[name], rtol=1e-5, atol=1e-5), name
    assert (a.mesh_id[~hit] == -1).all() and (a.uv[~hit] == 0).all()
    assert (a.bary[~hit] == 0).all() and np.isinf(a.view_depth[~hit]).all()


@pytest.mark.parametrize(("outputs", "message"), [
    (("colour",), "outputs: 'colour' is not one of 'color'"),
    ((), "outputs: expected a non-empty list"),
    ("color", "outputs: expected a non-empty list"),
    (("depth", "depth"), "names a channel twice"),
])
def test_bad_outputs_are_refused(ctx, outputs, message):
    with pytest.raises(ValueError, match=message):
        cr.render(ctx, sphere_scene(), resolution=(8, 8), outputs=outputs)


def test_exr_carries_every_channel_by_name(ctx, tmp_path):
    frame = cr.render(ctx, sphere_scene(), resolution=(20, 24), outputs=ALL)
    frame.write(tmp_path / "all.exr")
    pixels, names = io.read_image(tmp_path / "all.exr")
    for name, channels in io.EXR_CHANNELS.items():
        values = frame.outputs[name].reshape(20, 24, -1).astype(np.float32)
        got = np.stack([pixels[..., names.index(c)] for c in channels], -1)
        assert np.array_equal(got, values), name


def test_png_pictures_of_normals_and_a_missing_channel(ctx, tmp_path):
    frame = cr.render(ctx, sphere_scene(), resolution=(20, 24), outputs=("normal",))
    frame.write(tmp_path / "n.png", "normal")
    png, _ = io.read_image(tmp_path / "n.png")
    hit = np.any(frame.normal != 0, axis=2)
    # 8-bit quantization: half a step
    assert np.abs(png[hit][:, :3] - (frame.normal[hit] / 2 + 0.5)).max() <= 0.5 / 255 + 1e-6
    assert (png[~hit] == 0).all() and (png[hit][:, 3] == 1).all()
    with pytest.raises(ValueError, match="the frame has no 'color' channel"):
        frame.write(tmp_path / "c.png")


def test_cli_outputs_and_the_normal_picture(tmp_path):
    exr, png = tmp_path / "spot.exr", tmp_path / "spot.png"
    assert main(["render", "configs/scenes/spot.toml", "-o", str(exr), "--resolution",
                 "32x24", "--outputs", "depth,normal,mesh_id"]) == 0
    _, names = io.read_image(exr)
    assert set(names) == {"Z", "N.X", "N.Y", "N.Z", "mesh_id"}
    assert main(["render", "configs/scenes/spot.toml", "-o", str(png), "--resolution",
                 "32x24", "--output-png-of", "normal"]) == 0
    pixels, _ = io.read_image(png)
    assert pixels[..., 3].max() == 1 and pixels[..., 2].max() > 0.9  # normals face the camera
    with pytest.raises(SystemExit) as exit_code:  # argparse's own exit for a bad option
        main(["render", "configs/scenes/spot.toml", "-o", str(png), "--outputs",
              "depth,colour"])
    assert exit_code.value.code == 2



def test_interpolate_any_attribute_at_every_pixel(ctx):
    scene = sphere_scene()
    resolution = (36, 48)
    v, f = scene.meshes[0].data.vertices, scene.meshes[0].data.faces
    clip = to_clip(v, scene.camera.view_proj(resolution)).astype(np.float32)
    frags = cr.rasterize(ctx, clip, f, resolution)
    rng = np.random.default_rng(2)
    attributes = rng.normal(size=(len(v), 5))
    got = cr.interpolate(ctx, frags, attributes, f)
    hit = frags.tri_id >= 0
    b = frags.bary[hit].astype(np.float64)
    w = np.column_stack([1 - b.sum(axis=1), b])
    expected = (w[..., None] * attributes[f[frags.tri_id[hit]]]).sum(axis=1)
    # float32 attributes and weights: a few ulps of values of size ~3
    assert got.shape == (36, 48, 5) and np.allclose(got[hit], expected, atol=2e-6)
    assert (got[~hit] == 0).all()
    # positions interpolated so are the frame's "position" channel
    position = cr.interpolate(ctx, frags, v, f)
    frame = cr.render(ctx, scene, resolution=resolution, outputs=("position",))
    assert np.allclose(position, frame.position, atol=1e-6)
    assert cr.interpolate(ctx, frags, v[:, 0], f).shape == (36, 48, 1)


def test_interpolate_refuses_mismatched_inputs(ctx):
    frags = cr.rasterize(ctx, np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1]],
                                       np.float32), [[0, 1, 2]], (8, 8))
    with pytest.raises(ValueError, match="attributes: expected shape"):
        cr.interpolate(ctx, frags, np.ones((3, 2, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"faces: indices must lie in \[0, 2\)"):
        cr.interpolate(ctx, frags, np.ones((2, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="fragments cover triangle 0, but faces has only 0"):
        cr.interpolate(ctx, frags, np.ones((3, 2)), np.zeros((0, 3), np.int32))
    with pytest.raises(TypeError, match="fragments: expected clraster.Fragments"):
        cr.interpolate(ctx, "frags", np.ones((3, 2)), [[0, 1, 2]])


def orbit(n: int) -> list[cr.Camera]:
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [cr.Camera(eye=(3.5 * np.sin(a), 0.8, 3.5 * np.cos(a)), fov_y=40) for a in angles]


def test_a_batch_equals_one_render_per_camera(ctx):
    scene = sphere_scene()
    cameras = orbit(5)
    outputs = ("color", "depth", "normal", "mesh_id")
    batch = cr.render_batch(ctx, scene, cameras, resolution=(24, 32), outputs=outputs,
                            shading="gouraud", spp=4)
    assert batch.color.shape == (5, 24, 32, 4) and batch.normal.shape == (5, 24, 32, 3)
    assert batch.tri_id is None and len(batch.frames) == 5
    for camera, frame, i in zip(cameras, batch.frames, range(5)):
        single = cr.render(ctx, dataclasses.replace(scene, camera=camera), resolution=(24, 32),
                           outputs=outputs, shading="gouraud", spp=4)
        for name in outputs:
            assert np.array_equal(single.outputs[name], batch.outputs[name][i]), name
            assert np.shares_memory(frame.outputs[name], batch.outputs[name])
    assert frame.scene_cached  # the scene went to the device once
    assert not np.array_equal(batch.color[0], batch.color[1])  # the views differ


def test_batch_refuses_what_is_not_a_camera_list(ctx):
    with pytest.raises(TypeError, match="cameras: expected a non-empty sequence"):
        cr.render_batch(ctx, sphere_scene(), [], resolution=(8, 8))
    with pytest.raises(TypeError, match="cameras: expected a non-empty sequence"):
        cr.render_batch(ctx, sphere_scene(), [np.eye(4)], resolution=(8, 8))
    with pytest.raises(TypeError, match="unknown option 'shadin'"):
        cr.render_batch(ctx, sphere_scene(), orbit(1), resolution=(8, 8), shadin="flat")


@pytest.mark.parametrize("coordinates", ["mesh uv", "per-vertex mapping", "per-pixel mapping"])
def test_texture_transform_moves_the_coordinates_the_shader_uses(ctx, coordinates):
    from clraster.scene.mapping import apply_st

    mapping = None if coordinates == "mesh uv" else cr.Mapping.projection(
        "cylindrical", radius=1.0, height=2.0, per_pixel=coordinates == "per-pixel mapping")
    texture = cr.Texture(cr.textures.checkerboard(64, 8))
    plain = cr.Material(texture=texture, mapping=mapping)
    moved = dataclasses.replace(plain, uv_scale=(3.0, 2.0), uv_offset=(0.25, -0.5),
                                uv_rotation=30.0)
    camera = cr.Camera(eye=(0.5, 0.8, 4.0))
    frames = [cr.render(ctx, cr.Scene((cr.Mesh(cr.meshes.cylinder(caps=False), m),),
                                      camera=camera), resolution=(40, 40),
                        outputs=("tri_id", "uv", "color")) for m in (plain, moved)]
    hit = frames[0].tri_id >= 0
    assert hit.sum() > 300
    expected = apply_st(moved.uv_matrix(), frames[0].uv[hit].astype(np.float64))
    # float32 coordinates of size ~4: a few ulps
    assert np.allclose(frames[1].uv[hit], expected, atol=2e-5)
    assert np.abs(frames[1].color - frames[0].color).max() > 0.5  # the checker moved


def test_texture_transform_matrix_is_khr_texture_transforms():
    m = cr.Material(uv_scale=(2.0, 3.0), uv_offset=(0.5, 0.25), uv_rotation=90.0).uv_matrix()
    # KHR_texture_transform: T * R * S with R = [[cos, sin], [-sin, cos]]
    assert np.allclose(m, [[0, 3, 0.5], [-2, 0, 0.25]])
    with pytest.raises(ValueError, match="material.uv_scale: .* must not be zero"):
        cr.Material(uv_scale=(0.0, 1.0))


def test_partial_cylinder_and_sphere_ranges_in_closed_form():
    from clraster.scene.mapping import map_points

    cylinder = cr.Mapping(surface="cylinder", ray="surface_normal", height=2.0,
                          angle_range=(90.0, 180.0), height_range=(0.0, 1.0))
    # reference (0, 0, 1) is angle 0; axis y; third = axis x reference = +x at 90 degrees
    a = np.radians(135.0)
    point = np.array([[np.sin(a), 0.25, np.cos(a)]])
    st = map_points(cylinder, point, point * [1, 0, 1])
    assert np.allclose(st, [[0.5, 0.75]])  # half way through the angles, 1/4 up the band
    sphere = cr.Mapping(surface="sphere", ray="surface_normal", latitude_range=(0.0, 90.0))
    lat = np.radians(45.0)
    point = np.array([[0.0, np.sin(lat), np.cos(lat)]])
    assert np.allclose(map_points(sphere, point, point)[0, 1], 0.5)  # the northern half


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"surface": "plane", "angle_range": (0.0, 90.0)}, "angle_range: applies to cylinder"),
    ({"surface": "sphere", "angle_range": (90.0, 10.0)}, "angle_range: .* start < end"),
    ({"surface": "sphere", "latitude_range": (-100.0, 0.0)}, "latitude_range: "),
    ({"surface": "cylinder", "height_range": (1.0, 1.0)}, "height_range: .* low < high"),
])
def test_bad_ranges_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cr.Mapping(ray="surface_normal", **kwargs)


def test_a_texture_on_part_of_a_sphere_per_pixel_matches_the_host_mapping(ctx):
    from clraster.scene.mapping import apply_st, map_points

    mapping = cr.Mapping(surface="sphere", ray="surface_normal", angle_range=(30.0, 150.0),
                         latitude_range=(-30.0, 60.0))
    material = cr.Material(texture=cr.Texture(cr.textures.checkerboard(64, 8), wrap="clamp"),
                           mapping=mapping, uv_scale=(2.0, 1.0))
    scene = cr.Scene((cr.Mesh(cr.meshes.uv_sphere(segments=16, rings=8), material),),
                     camera=cr.Camera(eye=(3.0, 1.0, 2.0)))
    frame = cr.render(ctx, scene, resolution=(64, 64), outputs=("tri_id", "position", "uv"))
    sel = away_from_edges(frame.tri_id) & (frame.tri_id >= 0)
    p = frame.position[sel].astype(np.float64)
    n = p / np.linalg.norm(p, axis=1, keepdims=True)
    expected = apply_st(material.uv_matrix(), map_points(mapping, p, n))
    # The sphere's own rays run from its centre (no normals involved): float32 kernels
    # against float64 through the same formulas, s scaled by 2 * 3 by the range and uv_scale
    assert sel.sum() > 100
    assert np.abs(frame.uv[sel] - expected).max() < 1e-3
