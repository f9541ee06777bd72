"""Detector routes: multipart with a ``frame`` file part and a ``request`` JSON form field."""

from typing import Annotated, TypeVar

from fastapi import APIRouter, Depends, File, Form, Request, UploadFile
from pydantic import ValidationError

from schemas.base import WireModel
from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from services.common.app import require_ready
from services.common.errors import ServiceError, field_errors_from_pydantic, validation_problem

router = APIRouter(prefix="/v1", dependencies=[Depends(require_ready)])

Model = TypeVar("Model", bound=WireModel)


def _parse(model: type[Model], raw: str) -> Model:
    """The ``request`` form field → its model; errors name ``request.<field>``."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        errors = field_errors_from_pydantic(exc.errors())
        for e in errors:
            e.field = "request" if e.field in ("", "body") else f"request.{e.field}"
        problem = validation_problem(errors, None)
        raise ServiceError(422, problem.title, problem.detail, errors=errors, type_=problem.type) from None


async def _read_frame(frame: UploadFile, request: Request) -> bytes:
    limit = request.app.state.settings.max_frame_bytes
    data = await frame.read(limit + 1)
    if len(data) > limit:
        raise ServiceError.bad_field(
            "frame", f"larger than max_frame_bytes={limit}", status=413, title="Frame too large"
        )
    return data


@router.post("/detect", response_model=DetectResponse)
async def detect(
    request: Request,
    frame: Annotated[UploadFile, File(description="JPEG or PNG bytes of the camera frame.")],
    body: Annotated[str, Form(alias="request", description="JSON of DetectRequest.")],
) -> DetectResponse:
    detect_request = _parse(DetectRequest, body)
    return await request.app.state.detector.detect(await _read_frame(frame, request), detect_request)


@router.post("/describe", response_model=DescribeResponse)
async def describe(
    request: Request,
    frame: Annotated[UploadFile, File(description="JPEG or PNG bytes of the camera frame.")],
    body: Annotated[str, Form(alias="request", description="JSON of DescribeRequest.")] = "{}",
) -> DescribeResponse:
    describe_request = _parse(DescribeRequest, body)
    return await request.app.state.detector.describe(await _read_frame(frame, request), describe_request)
