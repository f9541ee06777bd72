"""Offscreen frames on the CPU: one render thread owns every GL context.

OpenGL contexts belong to the thread that made them current, so all rendering (renderer
creation, drawing, closing) runs on a single dedicated thread; physics runs elsewhere, and a
frame takes the session lock only while the scene is copied into the renderer. Renderers (a GL
context and the model's uploaded meshes and textures each, tens of MB) are cached per session,
frame size and view slot in one LRU of at most ``max_renderers`` across all sessions; a session's
renderers are closed with it, and the freed heap is handed back to the OS (docs/design.md
"Failure and resource bounds"). Shadows and multisampling are off in the scene models
(measured: shadows are ~90% of the cost on llvmpipe; docs/benchmarks.md).
"""

import asyncio
import ctypes
import ctypes.util
import os
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import cv2
import mujoco
import numpy as np

from schemas.sim import FrameQuery, view_cameras
from services.sim.session import Session


class SessionClosed(RuntimeError):
    """A frame was asked of a session closed meanwhile."""


MEDIA_TYPES = {"jpeg": "image/jpeg", "png": "image/png"}


def encode(rgb: np.ndarray, fmt: str, quality: int) -> bytes:
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    if fmt == "png":
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError(f"could not encode a {fmt} frame")
    return buf.tobytes()


def render_views(session: Session, renderers: Sequence[tuple[str, mujoco.Renderer]]) -> tuple[np.ndarray, float]:
    """Each (camera, renderer) updated from the same instant under one hold of the session lock,
    then drawn; the views side by side (left to right) and the sim time they show."""
    with session.lock:
        for camera, renderer in renderers:
            renderer.update_scene(session.scene.data, camera=camera)
        sim_time = session.sim_time
    views = [renderer.render() for _, renderer in renderers]
    return (views[0] if len(views) == 1 else np.concatenate(views, axis=1)), sim_time


def _release_heap() -> None:
    """Give freed malloc arenas back to the OS (glibc's ``malloc_trim``; a no-op elsewhere): a closed
    renderer's buffers are freed, but without this the process keeps their pages."""
    name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(name) if name else None
    if libc is not None and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)


class FrameRenderer:
    """Renders session frames on its own thread, with at most ``max_renderers`` renderers cached."""

    def __init__(self, max_renderers: int = 16) -> None:
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-render")
        self.max_renderers = max_renderers
        self._renderers: OrderedDict[tuple[str, int, int, int], mujoco.Renderer] = OrderedDict()

    async def run(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    def render_rgb(self, session: Session, camera: str, width: int, height: int) -> tuple[np.ndarray, float]:
        """On the render thread: the frame as RGB and the sim time it shows.

        ``camera`` may join several cameras with '+': each is rendered at width × height by its own
        renderer from the same instant (render_views), so the frame is (len × width) wide.
        """
        if session.closed:
            raise SessionClosed(session.id)
        cameras = view_cameras(camera)
        return render_views(
            session, [(name, self._renderer(session, width, height, slot)) for slot, name in enumerate(cameras)]
        )

    def _renderer(self, session: Session, width: int, height: int, slot: int) -> mujoco.Renderer:
        key = (session.id, width, height, slot)
        renderer = self._renderers.get(key)
        if renderer is not None:
            self._renderers.move_to_end(key)
            return renderer
        while len(self._renderers) >= self.max_renderers:  # least recently used first
            _, evicted = self._renderers.popitem(last=False)
            evicted.close()
        renderer = mujoco.Renderer(session.scene.model, height=height, width=width)
        self._renderers[key] = renderer
        return renderer

    @property
    def cached(self) -> int:
        return len(self._renderers)

    def frame(self, session: Session, query: FrameQuery) -> tuple[bytes, float]:
        rgb, sim_time = self.render_rgb(session, query.camera, query.width, query.height)
        return encode(rgb, query.format, query.quality), sim_time

    def forget(self, session_id: str) -> None:
        """On the render thread: close the renderers of a closed session and release their memory."""
        keys = [k for k in self._renderers if k[0] == session_id]
        for key in keys:
            self._renderers.pop(key).close()
        if keys:
            _release_heap()

    def self_test(self) -> dict:
        """On the render thread: prove offscreen GL works (the service's 'backend' load)."""
        model = mujoco.MjModel.from_xml_string(
            '<mujoco><visual><quality shadowsize="0" offsamples="0"/></visual>'
            '<worldbody><light pos="0 0 1"/><geom type="box" size="0.1 0.1 0.1" rgba="1 0 0 1"/>'
            '<camera name="c" pos="0 -1 0.3" xyaxes="1 0 0 0 0.3 1"/></worldbody></mujoco>'
        )
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, height=32, width=32) as renderer:
            renderer.update_scene(data, camera="c")
            rgb = renderer.render()
        if rgb.shape != (32, 32, 3) or int(rgb[..., 0].max()) == 0:
            raise RuntimeError("offscreen rendering produced an empty frame")
        return {"mujoco": mujoco.__version__, "gl": os.environ.get("MUJOCO_GL", "default")}

    def close(self) -> None:
        def _close_all() -> None:
            for renderer in self._renderers.values():
                renderer.close()
            self._renderers.clear()

        self._executor.submit(_close_all).result()
        self._executor.shutdown(wait=True)
