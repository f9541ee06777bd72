"""One error type per service, mapped to RFC 9457 problem JSON in one place."""

import logging
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from schemas.problem import PROBLEM_MEDIA_TYPE, FieldError, Problem

log = logging.getLogger("doremi.service")


class ServiceError(Exception):
    """An error a route raises on purpose; becomes problem JSON with its status.

    ``errors`` names the offending fields, so a client can point at what to fix.
    """

    def __init__(
        self,
        status: int,
        title: str,
        detail: str | None = None,
        *,
        errors: Sequence[FieldError] = (),
        type_: str = "about:blank",
        extensions: dict[str, Any] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail or title)
        self.headers = headers
        self.status = status
        self.title = title
        self.detail = detail
        self.errors = list(errors)
        self.type = type_
        self.extensions = extensions or {}
        self.headers = headers  # e.g. Retry-After on a 503

    @classmethod
    def bad_field(cls, field: str, reason: str, *, status: int = 422, title: str = "Invalid request") -> "ServiceError":
        return cls(status, title, f"{field}: {reason}", errors=[FieldError(field=field, reason=reason)])


def problem_response(problem: Problem, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(
        problem.model_dump(exclude_none=True),
        status_code=problem.status,
        media_type=PROBLEM_MEDIA_TYPE,
        headers=headers,
    )


def field_errors_from_pydantic(errors: Sequence[dict[str, Any]]) -> list[FieldError]:
    """Pydantic/FastAPI error dicts → FieldError, with the 'body'/'query' prefix kept for clarity."""
    out = []
    for err in errors:
        loc = [str(part) for part in err.get("loc", ())]
        out.append(
            FieldError(field=".".join(loc) or "body", reason=str(err.get("msg", "invalid")), type=err.get("type"))
        )
    return out


def validation_problem(errors: list[FieldError], instance: str | None) -> Problem:
    detail = "; ".join(f"{e.field}: {e.reason}" for e in errors[:5])
    return Problem(
        type="https://doremi.dev/problems/validation",
        title="Request validation failed",
        status=422,
        detail=detail,
        instance=instance,
        errors=errors,
    )


def install_problem_handlers(app: FastAPI) -> None:
    """Every error leaves the service as problem JSON: validation, HTTP (404/405/...), ours, crashes."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(validation_problem(field_errors_from_pydantic(exc.errors()), request.url.path))

    @app.exception_handler(ValidationError)
    async def _model_validation(request: Request, exc: ValidationError) -> JSONResponse:
        return problem_response(validation_problem(field_errors_from_pydantic(exc.errors()), request.url.path))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        title = {
            400: "Malformed request body",
            404: "Not found",
            405: "Method not allowed",
            413: "Request body too large",
        }.get(exc.status_code, "HTTP error")
        detail = exc.detail if isinstance(exc.detail, str) else None
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"no route {request.method} {request.url.path}"
        return problem_response(
            Problem(title=title, status=exc.status_code, detail=detail, instance=request.url.path),
            headers=getattr(exc, "headers", None),
        )

    @app.exception_handler(ServiceError)
    async def _service(request: Request, exc: ServiceError) -> JSONResponse:
        return problem_response(
            Problem(
                type=exc.type,
                title=exc.title,
                status=exc.status,
                detail=exc.detail,
                instance=request.url.path,
                errors=exc.errors,
                extensions=exc.extensions,
            ),
            headers=exc.headers,
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        # the exception's text can hold paths and internals: it goes to the service's log, not to the client
        log.error("%s %s failed", request.method, request.url.path, exc_info=exc)
        return problem_response(
            Problem(
                title="Internal server error",
                status=500,
                detail="the service failed on this request; its log has the error",
                instance=request.url.path,
            )
        )
