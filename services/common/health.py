"""``/healthz`` (the process is alive) and ``/readyz`` (its backend is loaded)."""

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from schemas.problem import Problem
from services.common.errors import problem_response


def health_router() -> APIRouter:
    router = APIRouter()

    @router.get("/healthz", include_in_schema=False)
    async def healthz(request: Request) -> dict:
        return {"status": "ok", "service": request.app.state.service_name}

    @router.get("/readyz", include_in_schema=False)
    async def readyz(request: Request) -> JSONResponse:
        state = request.app.state
        if not getattr(state, "ready", False):
            reason = getattr(state, "not_ready_reason", None) or "backend is loading"
            # A failed load is permanent: say so, so a launcher stops waiting at once.
            failed = getattr(state, "load_error", None) is not None
            return problem_response(
                Problem(
                    title="Service not ready",
                    status=503,
                    detail=reason,
                    instance=request.url.path,
                    extensions={"load_failed": failed},
                ),
                headers={"Retry-After": "1"},
            )
        answer = {"status": "ready", "service": state.service_name, **getattr(state, "ready_info", {})}
        check = getattr(state, "check", None)
        if check is not None:
            try:
                answer |= await check(request.app)
            except Exception as exc:  # a remote backend that does not answer: not ready, for now
                return problem_response(
                    Problem(
                        title="Service not ready",
                        status=503,
                        detail=str(exc) or type(exc).__name__,
                        instance=request.url.path,
                        extensions={"load_failed": False},
                    ),
                    headers={"Retry-After": "5"},
                )
        return JSONResponse(answer)

    return router
