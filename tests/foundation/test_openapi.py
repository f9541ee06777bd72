"""Every route of every service's OpenAPI document: an example for each request and response
body that validates against its own schema, problem JSON for every error, and the status codes
and content types the document names are the ones the service serves (called on in-process
apps with each route's example, with a bad request, and before its backend is ready)."""

import asyncio
import io
import json
import re

import httpx
import pytest
from jsonschema import Draft202012Validator
from PIL import Image

from orchestrator.config import OrchestratorSettings
from orchestrator.main import create_app as orchestrator_app
from orchestrator.stack import open_stack
from schemas.problem import PROBLEM_MEDIA_TYPE
from services.common.testing import running_app
from services.detector.main import create_app as detector_app
from services.planner.main import create_app as planner_app
from services.sim.main import create_app as sim_app

pytestmark = pytest.mark.slow

METHODS = ("get", "post", "put", "patch", "delete")
BINARY_MAGIC = {"image/jpeg": b"\xff\xd8", "image/png": b"\x89PNG", "video/mp4": b"ftyp"}
PART_MEDIA = {"frame": "image/jpeg"}


def _jpeg() -> bytes:
    out = io.BytesIO()
    Image.new("RGB", (224, 224), (120, 110, 100)).save(out, format="JPEG")
    return out.getvalue()


def validate(doc: dict, schema: dict, instance, where: str) -> None:
    errors = sorted(Draft202012Validator({**schema, "components": doc["components"]}).iter_errors(instance), key=str)
    assert not errors, f"{where}: {errors[0].message} at {list(errors[0].absolute_path)}"


def operations(doc: dict):
    """(path, method, operation), every DELETE last (it ends what the other routes use)."""
    ops = [
        (path, method, op) for path, item in doc["paths"].items() for method, op in item.items() if method in METHODS
    ]
    return sorted(ops, key=lambda o: o[1] == "delete")


def _binary(media_type: str) -> bool:
    return media_type in BINARY_MAGIC


def check_documented(doc: dict, path: str, method: str, op: dict) -> None:
    where = f"{method.upper()} {path}"
    assert "HTTPValidationError" not in json.dumps(op), f"{where}: FastAPI's default error schema"
    body = op.get("requestBody")
    for media_type, media in (body or {}).get("content", {}).items():
        assert "example" in media, f"{where}: no request example ({media_type})"
        validate(doc, media["schema"], media["example"], f"{where} request example")
        if media_type == "multipart/form-data":
            schema = doc["components"]["schemas"][media["schema"]["$ref"].rsplit("/", 1)[-1]]
            for part, prop in schema["properties"].items():
                assert part in media["encoding"], f"{where}: part {part} has no media type"
                if "contentSchema" in prop:  # a JSON part: the example's JSON is an instance of its model
                    assert media["encoding"][part]["contentType"] == "application/json"
                    validate(doc, prop["contentSchema"], json.loads(media["example"][part]), f"{where} part {part}")
    for param in op.get("parameters", []):
        examples = param["schema"].get("examples") or ([param["example"]] if "example" in param else [])
        if param["required"]:
            assert examples, f"{where}: required parameter {param['name']} has no example"
        for example in examples:
            validate(doc, param["schema"], example, f"{where} parameter {param['name']}")
    responses = op["responses"]
    expected = set()
    if body:
        expected |= {"413", "415", "422"}
    if op.get("parameters"):
        expected.add("422")
    assert expected <= set(responses), f"{where}: {sorted(expected - set(responses))} not documented"
    assert "503" in responses, f"{where}: the 503 of a loading backend is not documented"
    for status, response in responses.items():
        for media_type, media in response.get("content", {}).items():
            if int(status) >= 400:
                assert media_type == PROBLEM_MEDIA_TYPE, f"{where} {status}: {media_type}, not problem JSON"
            if _binary(media_type):
                continue
            assert "example" in media, f"{where} {status}: no example ({media_type})"
            if "json" in media_type:
                validate(doc, media["schema"], media["example"], f"{where} {status} example")
            else:
                assert isinstance(media["example"], str) and media["example"]


def check_served(doc: dict, path: str, method: str, op: dict, response: httpx.Response) -> None:
    where = f"{method.upper()} {path} (served {response.status_code}: {response.text[:300]!r})"
    documented = op["responses"]
    assert str(response.status_code) in documented, f"{where}: status not documented ({sorted(documented)})"
    content = documented[str(response.status_code)].get("content", {})
    media_type = response.headers.get("content-type", "").split(";")[0]
    if not content:
        assert response.content == b"", where
        return
    assert media_type in content, f"{where}: content type {media_type!r}, documented {sorted(content)}"
    if _binary(media_type):
        assert BINARY_MAGIC[media_type] in response.content[:12], f"{where}: not {media_type} bytes"
    elif media_type == "text/event-stream":
        assert re.search(r"^id: \d+\nevent: \w+\ndata: \{", response.text, re.M), where
    else:
        validate(doc, content[media_type]["schema"], response.json(), where)


def _url(path: str, op: dict, ids: dict[str, str], *, unknown: bool = False) -> str:
    for param in op.get("parameters", []):
        if param["in"] == "path":
            example = param["schema"]["examples"][0]
            # ids the service gave fill the parameters they name; others (a frame number) take the example
            value = example if unknown or param["name"] not in ids else ids[param["name"]]
            path = path.replace("{" + param["name"] + "}", str(value))
    return path


async def call_example(client, path, method, op, ids, *, unknown: bool = False) -> httpx.Response:
    """The route called with its example, its path parameters the ids the service gave (or,
    ``unknown``, the document's example ids, which name nothing)."""
    url = _url(path, op, ids, unknown=unknown)
    content = op.get("requestBody", {}).get("content", {})
    if "application/json" in content:
        return await client.request(method, url, json=content["application/json"]["example"])
    if "multipart/form-data" in content:
        example = content["multipart/form-data"]["example"]
        files = {"frame": ("frame.jpg", _jpeg(), PART_MEDIA["frame"])}
        return await client.request(method, url, files=files, data={"request": example["request"]})
    return await client.request(method, url)


async def bad_calls(client, path, method, op, ids) -> list[httpx.Response]:
    """What a newcomer gets wrong: an unknown id, a misspelt field, a body of another media type, a missing part,
    a parameter out of range."""
    out = []
    if any(p["in"] == "path" for p in op.get("parameters", [])):
        out.append(await call_example(client, path, method, op, ids, unknown=True))
    url = _url(path, op, ids)
    content = op.get("requestBody", {}).get("content", {})
    if "application/json" in content:
        out.append(await client.request(method, url, json={"not_a_field": 1}))
        out.append(await client.request(method, url, content=b"{}", headers={"content-type": "text/plain"}))
    if "multipart/form-data" in content:
        out.append(await client.request(method, url, data={"request": "{}"}))  # no frame
        out.append(await client.request(method, url, json={"request": {}}))
    for param in op.get("parameters", []):
        schema = param["schema"]
        if param["in"] == "query" and "minimum" in schema:
            out.append(await client.request(method, url, params={param["name"]: schema["minimum"] - 1}))
    return out


async def walk(client: httpx.AsyncClient, first: tuple[str, str] | None = None, on_first=None) -> dict:
    """Check and call every route; ``first`` (path, method) makes what the others use (a session,
    a task): it runs first, its id fills the path parameters, then ``on_first(answer)`` runs."""
    ids: dict[str, str] = {}
    doc = (await client.get("/openapi.json")).json()
    assert "HTTPValidationError" not in json.dumps(doc)
    ops = operations(doc)
    if first is not None:
        ops.sort(key=lambda o: (o[0], o[1]) != first)
    for path, method, op in ops:
        check_documented(doc, path, method, op)
        response = await call_example(client, path, method, op, ids)
        assert response.status_code < 400 or (method, response.status_code) == ("delete", 409), response.text
        check_served(doc, path, method, op, response)
        if (path, method) == first:
            body = response.json()
            ids["session_id" if "session_id" in body else "task_id"] = body.get("session_id") or body["id"]
            if on_first is not None:
                await on_first(body)
        for bad in await bad_calls(client, path, method, op, ids):
            assert bad.status_code >= 400, f"{method} {path}: a bad request got {bad.status_code}"
            check_served(doc, path, method, op, bad)
    return doc


async def walk_unready(app) -> None:
    """Before the backend is loaded every /v1 route answers the documented 503."""
    doc = app.openapi()
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://unready") as client:
        for path, method, op in operations(doc):
            ids = {p["name"]: p["schema"]["examples"][0] for p in op.get("parameters", []) if p["in"] == "path"}
            response = await call_example(client, path, method, op, ids)
            assert response.status_code == 503, f"{method} {path}: {response.status_code}"
            check_served(doc, path, method, op, response)


async def test_planner_document_and_service_agree():
    app = planner_app()
    await walk_unready(planner_app())
    async with running_app(app) as client:
        await walk(client)


async def test_detector_document_and_service_agree():
    await walk_unready(detector_app())
    async with running_app(detector_app()) as client:
        doc = await walk(client)
    assert {"DetectRequest", "DescribeRequest"} <= set(doc["components"]["schemas"])
    detect = doc["paths"]["/v1/detect"]["post"]["requestBody"]["content"]["multipart/form-data"]
    part = doc["components"]["schemas"][detect["schema"]["$ref"].rsplit("/", 1)[-1]]["properties"]["request"]
    assert part["contentSchema"] == {"$ref": "#/components/schemas/DetectRequest"}
    assert "scene" in doc["components"]["schemas"]["DetectRequest"]["properties"]


async def test_sim_document_and_service_agree():
    await walk_unready(sim_app())
    async with running_app(sim_app()) as client:
        doc = await walk(client, first=("/v1/sessions", "post"))
    step = doc["components"]["schemas"]["StepRequest"]["properties"]["dt_s"]
    assert "physics steps" in step["description"]


async def test_orchestrator_document_and_service_agree(tmp_path):
    settings = OrchestratorSettings(db_path=str(tmp_path / "orch.sqlite3"), video_dir=str(tmp_path / "videos"))
    await walk_unready(orchestrator_app(settings))
    async with open_stack(settings) as services:
        app = orchestrator_app(settings, services=lambda request: services)
        async with running_app(app) as client:

            async def ended(accepted: dict) -> None:
                assert set(accepted["links"]) == {"self", "events", "video"}
                async with asyncio.timeout(300):
                    while (await client.get(accepted["links"]["self"])).json()["status"] in ("queued", "running"):
                        await asyncio.sleep(0.2)

            doc = await walk(client, first=("/v1/tasks", "post"), on_first=ended)
            [task] = (await client.get("/v1/tasks")).json()["tasks"]
            bad = await client.get(f"/v1/tasks/{task['id']}/events", headers={"Last-Event-ID": "x"})
            check_served(
                doc, "/v1/tasks/{task_id}/events", "get", doc["paths"]["/v1/tasks/{task_id}/events"]["get"], bad
            )
            assert bad.status_code == 400
    assert "text/event-stream" in doc["paths"]["/v1/tasks/{task_id}/events"]["get"]["responses"]["200"]["content"]
