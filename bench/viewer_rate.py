"""Frames per second of `clraster view`: `python bench/viewer_rate.py [SCENE] [--resolution WxH]`.

Drives a viewer's WebSocket as the page does (aiohttp's client): a camera moving a
little each request, each request sent once the previous frame arrived, while dragging
(preview size, JPEG) and at rest (full size, PNG); medians of 40 frames after a
warm-up. What the browser adds (decoding, drawing) is not in it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import time
from pathlib import Path

from aiohttp import ClientSession, WSMsgType, web

from clraster.cli import _resolution
from clraster.view.server import Viewer, make_app

ROOT = Path(__file__).resolve().parents[1]


async def rate(scene: Path, resolution: tuple[int, int], frames: int) -> dict[str, float]:
    app = make_app(Viewer(scene, resolution))
    runner = web.AppRunner(app)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    port = site._server.sockets[0].getsockname()[1]
    results = {}
    async with ClientSession() as session, session.ws_connect(f"ws://127.0.0.1:{port}/ws") as ws:
        await ws.send_str(json.dumps({"type": "setup"}))
        setup = json.loads((await ws.receive()).data)
        camera = setup["camera"]
        for preview in (True, False):
            times = []
            for i in range(frames + 3):
                eye = list(camera["eye"])
                eye[0] += 0.002 * i
                start = time.perf_counter()
                await ws.send_str(json.dumps({"type": "view", "camera": dict(camera, eye=eye),
                                              "a": {}, "compare": "off", "channel": "color",
                                              "preview": preview}))
                meta = json.loads((await ws.receive()).data)
                for _ in range(meta["pictures"]):
                    assert (await ws.receive()).type == WSMsgType.BINARY
                if i >= 3:
                    times.append(time.perf_counter() - start)
            results["dragging" if preview else "at rest"] = 1 / statistics.median(times)
    await runner.cleanup()
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=str(ROOT / "configs/scenes/bunny.toml"))
    parser.add_argument("--resolution", type=_resolution, default="640x480")
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    result = asyncio.run(rate(Path(args.scene), args.resolution, args.frames))
    h, w = args.resolution
    for mode, fps in result.items():
        print(f"{Path(args.scene).name} at {w}x{h}, {mode}: {fps:.1f} frames/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
