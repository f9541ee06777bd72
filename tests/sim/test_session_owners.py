"""Sim sessions with tokens: each bound to the client that opened it; another client can neither
list, read, step, abort, film, check nor close it (it is "not found" to them), nor can a caller without a token."""

from pydantic import SecretStr

from services.common.testing import running_app
from services.sim.config import SimSettings
from services.sim.main import create_app

ALICE = "alice-0123456789abcdef"
BOB = "bob-0123456789abcdef0"
STACK = {"task": "stack_in_order", "params": {"blocks": ["blue", "red", "green"]}, "seed": 3}


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


async def test_a_session_is_its_openers_alone():
    app = create_app(SimSettings(tokens=SecretStr(f"alice:{ALICE},bob:{BOB}")))
    async with running_app(app) as client:
        assert (await client.post("/v1/sessions", json=STACK)).status_code == 401
        opened = await client.post("/v1/sessions", json=STACK, headers=bearer(ALICE))
        assert opened.status_code == 201, opened.text
        sid = opened.json()["session_id"]
        base = f"/v1/sessions/{sid}"
        calls = [
            ("GET", base, {}),
            ("POST", f"{base}/skill", {"json": {"skill": "Pick up the blue block"}}),
            ("POST", f"{base}/step", {"json": {"dt_s": 0.05}}),
            ("POST", f"{base}/abort", {}),
            ("GET", f"{base}/frame", {}),
            ("GET", f"{base}/state", {}),
            ("POST", f"{base}/check", {"json": {"constraints": ["blue block is on the table"]}}),
            ("DELETE", base, {}),
        ]
        for method, path, body in calls:
            for headers in ({}, bearer("not-a-token-of-anyone")):
                assert (await client.request(method, path, headers=headers, **body)).status_code == 401
            refused = await client.request(method, path, headers=bearer(BOB), **body)
            assert refused.status_code == 404, f"{method} {path}: {refused.status_code} {refused.text}"
            assert refused.json()["title"] == "Session not found"
        assert (await client.get("/v1/sessions", headers=bearer(BOB))).json() == {"sessions": []}
        assert (await client.get("/v1/sessions", headers=bearer(ALICE))).json() == {"sessions": [sid]}
        stepped = await client.post(f"{base}/step", json={"dt_s": 0.05}, headers=bearer(ALICE))
        assert stepped.status_code == 200 and abs(stepped.json()["sim_time_s"] - 0.05) < 1e-3  # bob stepped nothing
        assert (await client.delete(base, headers=bearer(ALICE))).status_code == 204
        assert (await client.get("/v1/sessions", headers=bearer(ALICE))).json() == {"sessions": []}
