"""The routes of every service: their problems documented and their body's media type enforced.

Each service's ``/v1`` routes come from :func:`service_router`, whose :class:`ServiceRoute`
documents in the OpenAPI document every problem (``application/problem+json``, RFC 9457) the
route can answer, as the kit serves them:

- 400 (a body that cannot be parsed, e.g. not UTF-8), 413 (body over ``max_body_bytes``), 415 (a
  body of another media type) and 422 (validation) for a route with a body; 422 for a route with
  parameters;
- 401 without a token the service accepts, when it has a list of them
  (:func:`services.common.auth.authenticate`, every ``/v1`` route);
- 503 while the backend loads (:func:`require_ready`, every ``/v1`` route);
- the route's own, given as ``responses=problems({404: "Session not found"})``.
"""

import re
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.routing import APIRoute

from schemas.problem import PROBLEM_MEDIA_TYPE, FieldError, Problem
from services.common.auth import authenticate
from services.common.errors import ServiceError

PROBLEM_REF = {"$ref": "#/components/schemas/Problem"}

KIT_TITLES = {
    400: "Malformed request body",
    401: "Unauthorized",
    413: "Request body too large",
    415: "Unsupported media type",
    422: "Request validation failed",
    503: "Service not ready",
}


async def require_ready(request: Request) -> None:
    """FastAPI dependency: 503 problem until the backend is loaded (async: a plain function would
    be run on the thread pool, a thread hop on every request)."""
    state = request.app.state
    if not getattr(state, "ready", False):
        raise ServiceError(503, "Service not ready", getattr(state, "not_ready_reason", None) or "backend is loading")


def problem_example(status: int, title: str, path: str, field: str = "body") -> dict[str, Any]:
    """A problem body as the kit serves it (``services/common/errors.py``); a 422 names ``field``."""
    if status == 422:
        problem = Problem(
            type="https://doremi.dev/problems/validation",
            title=title,
            status=status,
            detail=f"{field}: Field required",
            instance=path,
            errors=[FieldError(field=field, reason="Field required", type="missing")],
        )
    else:
        problem = Problem(title=title, status=status, detail=f"{title.lower()} (what and why)", instance=path)
    return problem.model_dump(mode="json", exclude_none=True)


def problems(titles: dict[int, str], path: str = "/v1/...") -> dict[int | str, dict[str, Any]]:
    """``responses=`` of the problems a route answers itself, by status and title."""
    return {status: _problem_response(status, title, path) for status, title in titles.items()}


def _problem_response(status: int, title: str, path: str, field: str = "body") -> dict[str, Any]:
    example = problem_example(status, title, path, field)
    return {
        "description": f"{title} (problem JSON, RFC 9457)",
        "content": {PROBLEM_MEDIA_TYPE: {"schema": PROBLEM_REF, "example": example}},
    }


def _media_matches(content_type: str, expected: str) -> bool:
    if expected == "application/json":
        return content_type == "application/json" or bool(re.fullmatch(r"application/[\w.+-]+\+json", content_type))
    if expected == "multipart/form-data":  # a form without its file part gets the 422 naming the part
        return content_type in (expected, "application/x-www-form-urlencoded")
    return content_type == expected


class ServiceRoute(APIRoute):
    """An ``APIRoute`` that documents the kit's problems and answers 415 to a body of another media type."""

    def __init__(self, path: str, endpoint, **kwargs: Any) -> None:
        super().__init__(path, endpoint, **kwargs)
        has_body = self.body_field is not None
        has_params = bool(self.dependant.query_params or self.dependant.path_params or self.dependant.header_params)
        kit = {}
        if has_body:
            kit |= {400: KIT_TITLES[400], 413: KIT_TITLES[413], 415: KIT_TITLES[415], 422: KIT_TITLES[422]}
        elif has_params:
            kit[422] = KIT_TITLES[422]
        if any(d.dependency is authenticate for d in self.dependencies):
            kit[401] = KIT_TITLES[401]
        if any(d.dependency is require_ready for d in self.dependencies):
            kit[503] = KIT_TITLES[503]
        params = self.dependant.query_params or self.dependant.header_params or self.dependant.path_params
        field = "body" if has_body else f"query.{params[0].alias}" if params else "body"
        for status, title in kit.items():
            self.responses.setdefault(status, _problem_response(status, title, path, field))
        for status, response in self.responses.items():
            if isinstance(status, int) and status >= 400:
                response.setdefault("content", {}).setdefault(
                    PROBLEM_MEDIA_TYPE, {"schema": PROBLEM_REF, "example": problem_example(status, "Problem", path)}
                )

    def get_route_handler(self):
        handler = super().get_route_handler()
        expected = self.body_field.field_info.media_type if self.body_field is not None else None
        if expected is None:
            return handler

        async def checked(request: Request):
            content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
            if content_type and not _media_matches(content_type, expected):
                raise ServiceError(
                    415,
                    KIT_TITLES[415],
                    f"{request.method} {self.path} takes {expected}, not {content_type}",
                    errors=[FieldError(field="content-type", reason=f"must be {expected}")],
                )
            return await handler(request)

        return checked


def service_router(prefix: str = "/v1", *, ready: bool = True) -> APIRouter:
    """A router of :class:`ServiceRoute` whose routes ask for a token (when the service has a list)
    and wait for the backend (503 until it is loaded)."""
    dependencies = [Depends(authenticate)] + ([Depends(require_ready)] if ready else [])
    return APIRouter(prefix=prefix, dependencies=dependencies, route_class=ServiceRoute)
