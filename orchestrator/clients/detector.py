"""Detector client: multipart frame + JSON request; detection has no side effect, so it is safe to retry."""

from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from orchestrator.clients.base import ServiceClient


class DetectorClient(ServiceClient):
    service = "detector"

    async def detect(self, frame: bytes, request: DetectRequest, *, media_type: str = "image/jpeg") -> DetectResponse:
        response = await self.request(
            "POST", "/v1/detect", operation="detect", safe=True,
            files={"frame": ("frame", frame, media_type)}, data={"request": request.model_dump_json()},
        )
        return DetectResponse.model_validate(response.json())

    async def describe(self, frame: bytes, request: DescribeRequest, *, media_type: str = "image/jpeg") -> DescribeResponse:
        response = await self.request(
            "POST", "/v1/describe", operation="describe", safe=True,
            files={"frame": ("frame", frame, media_type)}, data={"request": request.model_dump_json()},
        )
        return DescribeResponse.model_validate(response.json())
