"""Detector client over HTTP (``protocols.DetectorClient``): multipart frame + JSON request;
detection has no side effect, so it is safe to retry."""

from orchestrator.clients.base import ServiceCallError, ServiceClient
from orchestrator.clients.protocols import TrainedScenes
from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse


class HttpDetectorClient(ServiceClient):
    service = "detector"

    async def _ready(self, key: str):
        """One value of the detector's /readyz; None when it is not there or the detector cannot say."""
        try:
            response = await self.request("GET", "/readyz", operation="readyz", safe=True)
            return response.json().get(key)
        except (ServiceCallError, ValueError, AttributeError):
            return None

    async def camera(self) -> str | None:
        """The camera the detector's model reads (its /readyz 'camera'); None when it names none or cannot say."""
        camera = await self._ready("camera")
        return camera if isinstance(camera, str) and camera else None

    async def trained_scenes(self) -> TrainedScenes | None:
        """The scenes the detector's models were trained on (/readyz 'trained_scenes' and
        'allow_untrained_scene'); None when it does not say or cannot say now."""
        try:
            ready = (await self.request("GET", "/readyz", operation="readyz", safe=True)).json()
        except (ServiceCallError, ValueError):
            return None
        scenes = ready.get("trained_scenes") if isinstance(ready, dict) else None
        if not isinstance(scenes, list) or not all(isinstance(s, str) for s in scenes):
            return None
        return TrainedScenes(tuple(scenes), ready.get("allow_untrained_scene") is True)

    async def frames_per_s(self) -> float | None:
        """Frames per second of the detector's batched forward, measured at its load (/readyz 'frames_per_s')."""
        value = await self._ready("frames_per_s")
        return float(value) if isinstance(value, int | float) and value > 0 else None

    async def detect(self, frame: bytes, request: DetectRequest, *, media_type: str = "image/jpeg") -> DetectResponse:
        response = await self.request(
            "POST",
            "/v1/detect",
            operation="detect",
            safe=True,
            files={"frame": ("frame", frame, media_type)},
            data={"request": request.model_dump_json()},
        )
        return DetectResponse.model_validate(response.json())

    async def describe(
        self, frame: bytes, request: DescribeRequest, *, media_type: str = "image/jpeg"
    ) -> DescribeResponse:
        response = await self.request(
            "POST",
            "/v1/describe",
            operation="describe",
            safe=True,
            files={"frame": ("frame", frame, media_type)},
            data={"request": request.model_dump_json()},
        )
        return DescribeResponse.model_validate(response.json())
