"""Detector routes: multipart with a ``frame`` file part and a ``request`` part holding JSON.

The OpenAPI document gives the ``request`` part its model's schema (``contentSchema``, the
model in the components) and its media type (``encoding``), with an example of both parts.
"""

import json
from typing import Annotated, TypeVar

from fastapi import File, Form, Request, UploadFile
from pydantic import ValidationError

from schemas.base import WireModel
from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from services.common.errors import ServiceError, field_errors_from_pydantic, validation_problem
from services.common.routes import service_router

router = service_router()

FRAME = File(description="JPEG or PNG bytes of the camera frame (`GET /v1/sessions/{id}/frame` of the sim).")


def _json_part(model: type[WireModel], description: str):
    """The ``request`` form part: a string holding the JSON of ``model``, documented as such."""
    return Form(
        alias="request",
        description=description,
        json_schema_extra={
            "contentMediaType": "application/json",
            "contentSchema": {"$ref": f"#/components/schemas/{model.__name__}"},
        },
    )


def _multipart_doc(model: type[WireModel]) -> dict:
    """``openapi_extra``: each part's media type and an example request."""
    example = model.model_json_schema()["examples"][0]
    return {
        "requestBody": {
            "content": {
                "multipart/form-data": {
                    "encoding": {
                        "frame": {"contentType": "image/jpeg, image/png"},
                        "request": {"contentType": "application/json"},
                    },
                    "example": {"frame": "<JPEG bytes>", "request": json.dumps(example)},
                }
            }
        }
    }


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


@router.post("/detect", response_model=DetectResponse, openapi_extra=_multipart_doc(DetectRequest))
async def detect(
    request: Request,
    frame: Annotated[UploadFile, FRAME],
    body: Annotated[
        str, _json_part(DetectRequest, "JSON of DetectRequest: the constraints, and optionally the scene.")
    ],
) -> DetectResponse:
    """Judge each constraint on the frame: P('yes') of its yes/no question (paper 4.3)."""
    detect_request = _parse(DetectRequest, body)
    return await request.app.state.detector.detect(await _read_frame(frame, request), detect_request)


@router.post("/describe", response_model=DescribeResponse, openapi_extra=_multipart_doc(DescribeRequest))
async def describe(
    request: Request,
    frame: Annotated[UploadFile, FRAME],
    body: Annotated[str, _json_part(DescribeRequest, "JSON of DescribeRequest (optional; default {}).")] = "{}",
) -> DescribeResponse:
    """Describe the frame in words (Inner Monologue's scene descriptor)."""
    describe_request = _parse(DescribeRequest, body)
    return await request.app.state.detector.describe(await _read_frame(frame, request), describe_request)
