"""The OpenAPI document of a service, finished: problem JSON instead of FastAPI's default
``HTTPValidationError``, the models a route names only inside a multipart part, and an example
on every request and response body (the ``examples`` of its model, ``schemas/``)."""

from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel

from schemas.problem import Problem

REF_TEMPLATE = "#/components/schemas/{model}"
FASTAPI_DEFAULTS = ("HTTPValidationError", "ValidationError")


def install_openapi(app: FastAPI, description: str, models: Sequence[type[BaseModel]] = ()) -> None:
    """``app.openapi()`` builds the finished document once; ``models`` are added to its components."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            doc = get_openapi(title=app.title, version=app.version, description=description, routes=app.routes)
            app.openapi_schema = finish_document(doc, [Problem, *models])
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def finish_document(doc: dict[str, Any], models: Sequence[type[BaseModel]]) -> dict[str, Any]:
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    for model in models:
        schema = model.model_json_schema(ref_template=REF_TEMPLATE)
        schemas.update(schema.pop("$defs", {}))
        schemas[model.__name__] = schema
    for name in FASTAPI_DEFAULTS:
        schemas.pop(name, None)
    for operation in _operations(doc):
        for media in operation.get("requestBody", {}).get("content", {}).values():
            _add_example(media, schemas)
        for response in operation.get("responses", {}).values():
            for media in response.get("content", {}).values():
                _add_example(media, schemas)
    return doc


def _operations(doc: dict[str, Any]):
    for item in doc.get("paths", {}).values():
        for method, operation in item.items():
            if method in ("get", "put", "post", "delete", "patch"):
                yield operation


def _add_example(media: dict[str, Any], schemas: dict[str, Any]) -> None:
    if "example" in media or "examples" in media:
        return
    ref = media.get("schema", {}).get("$ref", "")
    examples = schemas.get(ref.rsplit("/", 1)[-1], {}).get("examples")
    if examples:
        media["example"] = examples[0]
