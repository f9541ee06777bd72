"""Offscreen frames on the CPU: one render thread owns every GL context.

OpenGL contexts belong to the thread that made them current, so all rendering (renderer
creation, drawing, closing) runs on a single dedicated thread; physics runs elsewhere, and a
frame takes the session lock only while the scene is copied into the renderer. Renderers are
cached per session and frame size. Shadows and multisampling are off in the scene models
(NOTES: shadows are ~90% of the cost on llvmpipe).
"""

import asyncio
import os
from concurrent.futures import ThreadPoolExecutor

import cv2
import mujoco
import numpy as np

from schemas.sim import FrameQuery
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


class FrameRenderer:
    """Renders session frames on its own thread."""

    def __init__(self) -> None:
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-render")
        self._renderers: dict[tuple[str, int, int], mujoco.Renderer] = {}

    async def run(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    def render_rgb(self, session: Session, camera: str, width: int, height: int) -> tuple[np.ndarray, float]:
        """On the render thread: the frame as RGB and the sim time it shows."""
        if session.closed:
            raise SessionClosed(session.id)
        key = (session.id, width, height)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = mujoco.Renderer(session.scene.model, height=height, width=width)
            self._renderers[key] = renderer
        with session.lock:
            renderer.update_scene(session.scene.data, camera=camera)
            sim_time = session.sim_time
        return renderer.render(), sim_time

    def frame(self, session: Session, query: FrameQuery) -> tuple[bytes, float]:
        rgb, sim_time = self.render_rgb(session, query.camera, query.width, query.height)
        return encode(rgb, query.format, query.quality), sim_time

    def forget(self, session_id: str) -> None:
        """On the render thread: close the renderers of a closed session."""
        for key in [k for k in self._renderers if k[0] == session_id]:
            self._renderers.pop(key).close()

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
