"""`clraster view`: a scene in the browser, rendered live.

An aiohttp server on one OpenCL context. The page (static/) sends what it wants as
JSON over a WebSocket: the camera, one variant (render options, a texture filter's
max_aniso, a material's mapping) or two with a comparison (split, difference), the
channel shown, and whether the view is moving (then frames are made at a preview
size). One render thread makes frames; each connection keeps only its newest request,
so a request that arrives while a frame is made replaces any that waited (no backlog).
A frame goes back as JSON (time, stages, variant key, the camera as a scene file's
[camera] table) followed by its pictures as binary messages. Saving (POST /save)
renders the current view at full size and returns it as PNG (frame.write's, the same
file `clraster render` writes) or EXR. The scene file is read again when it changes;
an error in it is shown on the page and the server goes on.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import tempfile
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..context import Context
from ..frame.render import Frame, render
from ..options import FIELDS, RenderOptions
from ..scene.mapping import PROJECTIONS, Mapping
from ..scene.model import Camera, Scene
from ..scene.toml import load_scene
from . import pictures

STATIC = Path(__file__).parent / "static"
PREVIEW_SCALE = 0.5  # of each side, while the view moves
# The options the page offers: the CLI's own (RenderOptions' fields with a flag).
PAGE_OPTIONS = tuple(f for f in FIELDS if f.metadata["cli"] and f.name != "outputs")



class SceneError(ValueError):
    """The scene file cannot be loaded (its message names the file and the fault)."""


@dataclasses.dataclass
class _Loaded:
    scene: Scene | None
    error: str | None
    mtime: float


class Viewer:
    """The scene file, its latest good reading, and rendering of the page's requests
    (one at a time: `render_lock`)."""

    def __init__(self, scene_path: Path, resolution: tuple[int, int],
                 device: str | None = None) -> None:
        self.scene_path = scene_path
        self.resolution = resolution
        self.ctx = Context(device)
        self.render_lock = threading.Lock()
        self._loaded: _Loaded | None = None

    def scene(self) -> Scene:
        """The scene as the file now says (read again when it changed)."""
        try:
            mtime = self.scene_path.stat().st_mtime
        except OSError as exc:
            raise SceneError(f"{self.scene_path}: {exc.strerror or exc}") from None
        if self._loaded is None or self._loaded.mtime != mtime:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the page shows the frame instead
                    self._loaded = _Loaded(load_scene(self.scene_path), None, mtime)
            except (ValueError, TypeError, FileNotFoundError, MemoryError) as exc:
                self._loaded = _Loaded(None, str(exc), mtime)
        if self._loaded.error is not None:
            raise SceneError(self._loaded.error)
        return self._loaded.scene

    def setup(self) -> dict[str, Any]:
        """What the page needs to build its controls: the options with their choices
        and defaults, the channels, the textured meshes (for the mapping choice), the
        scene's camera, the resolution."""
        scene = self.scene()
        cam = scene.camera
        options = [{"name": f.name, "choices": list(f.metadata["choices"] or ()),
                    "default": f.default, "help": f.metadata["help"]} for f in PAGE_OPTIONS]
        return {"type": "setup", "options": options, "channels": list(pictures.CHANNELS),
                "mappings": ["scene's own", *PROJECTIONS],
                "textured": [{"index": i, "name": m.name or f"mesh {i}"}
                             for i, m in enumerate(scene.meshes) if m.material.texture],
                "camera": {"eye": list(cam.eye), "target": list(cam.target),
                           "up": list(cam.up), "fov_y": cam.fov_y},
                "resolution": [self.resolution[1], self.resolution[0]],
                "scene": str(self.scene_path)}

    def frame(self, request: dict[str, Any], variant: dict[str, Any], size: tuple[int, int],
              outputs: tuple[str, ...] | None = None) -> Frame:
        """One frame of a variant of the request, at `size` (H, W), with `outputs`
        (None: render's default channels)."""
        scene = self.scene()
        camera = _camera(request.get("camera"), scene.camera)
        scene = _variant_scene(dataclasses.replace(scene, camera=camera), variant)
        options = RenderOptions(**{k: v for k, v in variant.items()
                                   if k in RenderOptions.__dataclass_fields__},
                                **({"outputs": outputs} if outputs else {}))
        with self.render_lock, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return render(self.ctx, scene, options, resolution=size)

    def respond(self, request: dict[str, Any]) -> tuple[dict[str, Any], list[bytes]]:
        """The reply to a view request: its JSON and its pictures (A; with a
        comparison B, and their difference for "difference")."""
        channel = request.get("channel", "color")
        if channel not in pictures.CHANNELS:
            raise ValueError(f"channel: {channel!r} is not one of {pictures.CHANNELS}")
        h, w = self.resolution
        preview = bool(request.get("preview"))
        size = (max(1, round(h * PREVIEW_SCALE)), max(1, round(w * PREVIEW_SCALE))) \
            if preview else (h, w)
        compare = request.get("compare", "off")
        variants = [request.get("a", {})] + ([request.get("b", {})] if compare != "off" else [])
        shown, meta = [], []
        for variant in variants:
            start = time.perf_counter()
            frame = self.frame(request, variant, size, tuple({"color", channel}))
            seconds = time.perf_counter() - start
            shown.append(pictures.picture(frame.outputs, channel))
            meta.append({"ms": 1e3 * seconds,
                         "stages": {k: round(1e3 * v, 3) for k, v in frame.timings.items()},
                         "variant": variant_text(frame)})
        if compare == "difference":
            shown.append(pictures.difference(shown[0], shown[1]))
        kind = "jpeg" if preview else "png"
        camera = _camera(request.get("camera"), self.scene().camera)
        return ({"type": "frame", "preview": preview, "size": [size[1], size[0]],
                 "frames": meta, "compare": compare, "format": kind,
                 "camera_toml": camera_toml(camera), "pictures": len(shown)},
                [pictures.encoded(p, kind) for p in shown])

    def save(self, request: dict[str, Any], kind: str) -> bytes:
        """The current view's variant A at full size as a PNG (colour, as `clraster
        render` writes it) or an EXR (every channel)."""
        if kind not in ("png", "exr"):
            raise ValueError(f"format: {kind!r} is not 'png' or 'exr'")
        frame = self.frame(request, request.get("a", {}), self.resolution)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / f"view.{kind}"
            frame.write(path)
            return path.read_bytes()


def variant_text(frame: Frame) -> str:
    """The variant key as the page shows it: its kernels' build options."""
    key = frame.variant
    return (f"shade: {' '.join(key.shade_options)}; raster: "
            f"{' '.join(key.raster.build_options)}")


def camera_toml(camera: Camera) -> str:
    """A camera as a scene file's [camera] table (values exact: Python's repr)."""
    def vec(v: tuple[float, ...]) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    return (f"[camera]\neye = {vec(camera.eye)}\ntarget = {vec(camera.target)}\n"
            f"up = {vec(camera.up)}\nfov_y = {float(camera.fov_y)!r}\n"
            f"near = {float(camera.near)!r}\nfar = {float(camera.far)!r}\n")


def _camera(spec: dict[str, Any] | None, scene_camera: Camera) -> Camera:
    """The page's camera (eye, target, up, fov_y) with the scene's near and far."""
    if not spec:
        return scene_camera
    return dataclasses.replace(scene_camera, eye=tuple(spec["eye"]),
                               target=tuple(spec["target"]), up=tuple(spec["up"]),
                               fov_y=float(spec.get("fov_y", scene_camera.fov_y)))


def _variant_scene(scene: Scene, variant: dict[str, Any]) -> Scene:
    """The scene with the variant's material overrides: every textured material's
    max_aniso, one mesh's mapping (a projection fitted to its bounds)."""
    meshes = list(scene.meshes)
    if "max_aniso" in variant:
        aniso = float(variant["max_aniso"])
        meshes = [dataclasses.replace(m, material=dataclasses.replace(m.material,
                                                                       max_aniso=aniso))
                  if m.material.texture is not None else m for m in meshes]
    mapping = variant.get("mapping")
    if mapping and mapping.get("projection") in PROJECTIONS:
        i = int(mapping["mesh"])
        if not 0 <= i < len(meshes) or meshes[i].material.texture is None:
            raise ValueError(f"mapping: mesh {i} is not a textured mesh of the scene")
        v = meshes[i].data.vertices
        low, high = v.min(axis=0), v.max(axis=0)
        fitted = Mapping.projection(mapping["projection"], center=tuple((low + high) / 2),
                                    radius=float(np.max(high - low) / 2) or 1.0,
                                    height=float(high[1] - low[1]) or 1.0)
        meshes[i] = dataclasses.replace(meshes[i], material=dataclasses.replace(
            meshes[i].material, mapping=fitted))
    return dataclasses.replace(scene, meshes=tuple(meshes))


def make_app(viewer: Viewer):
    """The aiohttp application: the page, its files, the WebSocket, /save."""
    from aiohttp import WSMsgType, web

    executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="clraster-view")

    async def index(_request):
        return web.FileResponse(STATIC / "index.html")

    async def socket(request):
        ws = web.WebSocketResponse(max_msg_size=1 << 20)
        await ws.prepare(request)
        loop = asyncio.get_running_loop()
        newest: list[dict[str, Any] | None] = [None]
        wanted = asyncio.Event()

        async def send_error(message: str) -> None:
            if not ws.closed:
                await ws.send_str(json.dumps({"type": "error", "message": message}))

        async def renderer() -> None:
            while True:
                await wanted.wait()
                wanted.clear()
                job, newest[0] = newest[0], None
                if job is None:
                    continue
                try:
                    if job.get("type") == "setup":
                        reply, images = await loop.run_in_executor(executor, viewer.setup), []
                    else:
                        reply, images = await loop.run_in_executor(executor, viewer.respond,
                                                                   job)
                except (ValueError, TypeError, KeyError, MemoryError) as exc:
                    await send_error(str(exc))
                    continue
                if ws.closed:
                    return
                try:
                    await ws.send_str(json.dumps(reply))
                    for image in images:
                        await ws.send_bytes(image)
                except ConnectionResetError:  # the tab went away meanwhile
                    return

        task = asyncio.create_task(renderer())
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    job = json.loads(msg.data)
                except json.JSONDecodeError:
                    await send_error("a request that is not JSON")
                    continue
                newest[0] = job  # the newest replaces any still waiting
                wanted.set()
        finally:
            task.cancel()
        return ws

    async def save(request):
        kind = request.query.get("format", "png")
        try:
            body = await request.json()
            data = await asyncio.get_running_loop().run_in_executor(
                executor, viewer.save, body, kind)
        except (ValueError, TypeError, KeyError) as exc:
            return web.json_response({"error": str(exc)}, status=400)
        return web.Response(body=data, content_type="image/png" if kind == "png"
                            else "image/x-exr",
                            headers={"Content-Disposition":
                                     f'attachment; filename="view.{kind}"'})

    app = web.Application()
    app.add_routes([web.get("/", index), web.get("/ws", socket), web.post("/save", save),
                    web.static("/static", STATIC)])
    app.on_cleanup.append(lambda _app: _shutdown(executor))
    return app


async def _shutdown(executor: ThreadPoolExecutor) -> None:
    executor.shutdown(wait=False, cancel_futures=True)


def serve(scene_path: Path, resolution: tuple[int, int], host: str, port: int,
          open_browser: bool, device: str | None = None) -> int:
    """Serve the viewer until Ctrl-C (which the CLI turns into its one line, exit 130)."""
    from aiohttp import web

    viewer = Viewer(scene_path, resolution, device)
    app = make_app(viewer)

    async def start() -> None:
        runner = web.AppRunner(app)
        await runner.setup()
        site = web.TCPSite(runner, host, port)
        await site.start()
        bound = site._server.sockets[0].getsockname()[1]  # the port, when 0 asked any
        url = f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{bound}/"
        if host not in ("127.0.0.1", "localhost", "::1"):
            print(f"clraster view: warning: listening on {host}: anyone who can reach "
                  "this machine on that address can view the scene", flush=True)
        print(f"clraster view: {scene_path} at {url} (Ctrl-C stops)", flush=True)
        if open_browser:
            import webbrowser

            webbrowser.open(url)
        await asyncio.Event().wait()  # until interrupted

    asyncio.run(start())
    return 0
