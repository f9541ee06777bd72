"""`doremi up` runs the four real services as processes on loopback; stopping leaves none behind."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from doremi.launcher import LaunchError, RunningService, free_port, free_ports, port_is_free, wait_ready
from doremi.services import START_ORDER

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]


def _doremi(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "doremi.cli", *args], cwd=ROOT, capture_output=True, text=True, timeout=180, **kwargs
    )


def _port_args() -> tuple[list[str], dict[str, int]]:
    ports = dict(zip(START_ORDER, free_ports(len(START_ORDER))))
    args = [a for name, port in ports.items() for a in (f"--{name}-port", str(port))]
    return args, ports


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(")")[-1].split()[0] == "Z")


def _bad_requests(base: dict[str, str]) -> list[tuple[str, httpx.Response]]:
    """A wrong type, an extra field and an oversized body to one real route of each service."""
    out = []
    with httpx.Client(timeout=10) as client:
        out.append(
            (
                "planner wrong type",
                client.post(
                    f"{base['planner']}/v1/plan",
                    json={"instruction": 5, "scene": "tabletop", "admissible_skills": ["Done"]},
                ),
            )
        )
        out.append(
            ("sim extra field", client.post(f"{base['sim']}/v1/sessions", json={"task": "pick_place", "colour": "red"}))
        )
        out.append(
            (
                "orchestrator extra field",
                client.post(f"{base['orchestrator']}/v1/tasks", json={"task": "pick_place", "colour": "red"}),
            )
        )
        out.append(
            (
                "detector oversized",
                client.post(
                    f"{base['detector']}/v1/detect",
                    content=b"x" * (64 * 1024 * 1024),
                    headers={"content-type": "application/octet-stream"},
                ),
            )
        )
    return out


def test_up_detach_serves_all_four_then_down_stops_them(tmp_path):
    port_args, ports = _port_args()
    started = time.monotonic()
    up = _doremi("up", "--detach", "--state-dir", str(tmp_path), *port_args)
    assert up.returncode == 0, up.stdout + up.stderr
    ready_after_s = time.monotonic() - started
    record = json.loads((tmp_path / "services.json").read_text())["services"]
    try:
        assert {s["name"] for s in record} == set(START_ORDER)
        base = {s["name"]: s["url"] for s in record}
        with httpx.Client(timeout=5) as client:
            for name, url in base.items():
                assert client.get(f"{url}/healthz").json()["service"] == name
                assert client.get(f"{url}/readyz").status_code == 200
                assert "doremi_http_requests_total" in client.get(f"{url}/metrics").text
        status = _doremi("status", "--state-dir", str(tmp_path), "--json")
        assert status.returncode == 0, status.stdout + status.stderr
        shown = {s["name"]: s for s in json.loads(status.stdout)["services"]}
        assert {n: (s["url"], s["pid"], s["state"]) for n, s in shown.items()} == {
            s["name"]: (s["url"], s["pid"], "ready") for s in record
        }
        for label, response in _bad_requests(base):
            assert 400 <= response.status_code < 500, label
            assert response.headers["content-type"] == "application/problem+json", label
            problem = response.json()
            assert problem["errors"], label
    finally:
        down = _doremi("down", "--state-dir", str(tmp_path))
    assert down.returncode == 0, down.stdout + down.stderr
    assert not (tmp_path / "services.json").exists()
    assert [s["name"] for s in record if _alive(s["pid"])] == []
    after = _doremi("status", "--state-dir", str(tmp_path))
    assert after.returncode == 1 and "no detached services" in after.stdout
    print(f"doremi up --detach ready after {ready_after_s:.1f} s")


def test_foreground_up_stops_everything_on_sigterm(tmp_path):
    port_args, ports = _port_args()
    proc = subprocess.Popen(
        [sys.executable, "-m", "doremi.cli", "up", "--state-dir", str(tmp_path), *port_args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "press Ctrl-C" in line:
                break
        output = "".join(lines)
        assert "press Ctrl-C" in output, output
        pids = [int(line.split(" pid ")[1].split()[0]) for line in lines if " pid " in line]
        assert len(pids) == 4
        with httpx.Client(timeout=5) as client:
            for name, port in ports.items():
                assert client.get(f"http://127.0.0.1:{port}/readyz").status_code == 200, name
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.2)
    assert [pid for pid in pids if _alive(pid)] == []


def test_a_bad_setting_fails_up_with_one_line_naming_the_variable(tmp_path):
    env = {**os.environ, "PLANNER_BACKEND": "bogus"}
    up = _doremi("up", "--only", "planner", "--planner-port", str(free_port()), "--state-dir", str(tmp_path), env=env)
    assert up.returncode == 1
    assert up.stderr.splitlines()[0] == (
        "doremi up failed: planner cannot start: PLANNER_BACKEND='bogus' is not a planner backend; "
        "valid: hf, openai, symbolic"
    )
    assert "Traceback" not in up.stderr + up.stdout, "the traceback stays in the service log"
    [log] = (tmp_path / "logs").glob("planner-*.log")
    assert "Traceback" in log.read_text() and str(log) in up.stderr


def test_each_start_writes_its_own_log_with_a_line_per_request(tmp_path):
    for _ in range(2):
        port = free_port()
        up = _doremi("up", "--detach", "--only", "planner", "--planner-port", str(port), "--state-dir", str(tmp_path))
        assert up.returncode == 0, up.stdout + up.stderr
        try:
            with httpx.Client(timeout=5) as client:
                assert client.get(f"http://127.0.0.1:{port}/readyz").status_code == 200
                assert client.post(f"http://127.0.0.1:{port}/v1/plan", json={}).status_code == 422
        finally:
            assert _doremi("down", "--state-dir", str(tmp_path)).returncode == 0
    logs = sorted((tmp_path / "logs").glob("planner-*.log"))
    assert len(logs) == 2, "one log per start, none appended to"
    for log in logs:
        lines = [json.loads(line) for line in log.read_text().splitlines()]
        requests = [line for line in lines if line["logger"] == "doremi.request"]
        assert {(r["method"], r["path"], r["status"]) for r in requests} >= {
            ("GET", "/readyz", 200),
            ("POST", "/v1/plan", 422),
        }
        assert all(r["service"] == "planner" and r["duration_ms"] >= 0 and r["level"] == "info" for r in requests)
        assert all(line["service"] == "planner" for line in lines)


def test_up_only_orchestrator_reaches_the_services_at_the_ports_given(tmp_path):
    port_args, ports = _port_args()
    backends = _doremi("up", "--only", "planner,sim", "--detach", "--state-dir", str(tmp_path / "a"), *port_args)
    assert backends.returncode == 0, backends.stdout + backends.stderr
    try:
        env = {**os.environ, "ORCH_DB_PATH": str(tmp_path / "orch.sqlite3")}
        up = _doremi(
            "up", "--only", "orchestrator", "--detach", "--state-dir", str(tmp_path / "b"), *port_args, env=env
        )
        assert up.returncode == 0, up.stdout + up.stderr
        try:
            base = f"http://127.0.0.1:{ports['orchestrator']}"
            body = {"task": "pick_place", "detector": "oracle", "clock": "fast", "seed": 1}
            with httpx.Client(base_url=base, timeout=10) as client:
                task_id = client.post("/v1/tasks", json=body).json()["id"]
                deadline = time.monotonic() + 120
                while (record := client.get(f"/v1/tasks/{task_id}").json())["status"] in ("queued", "running"):
                    assert time.monotonic() < deadline
                    time.sleep(0.1)
            assert record["result"] is not None and record["result"]["n_planner_calls"] >= 1, record
            assert "failure" not in (record["error"] or ""), record
            for name, route in (("planner", "/v1/plan"), ("sim", "/v1/sessions")):  # answered by the given ports
                metrics = httpx.get(f"http://127.0.0.1:{ports[name]}/metrics", timeout=5).text
                assert f'route="{route}"' in metrics, (name, metrics[:2000])
        finally:
            _doremi("down", "--state-dir", str(tmp_path / "b"))
    finally:
        _doremi("down", "--state-dir", str(tmp_path / "a"))


def test_ports_drawn_together_are_distinct_and_free():
    ports = free_ports(16)
    assert len(set(ports)) == 16
    assert all(port_is_free("127.0.0.1", port) for port in ports + [free_port()])


def test_a_service_whose_port_another_service_answers_on_fails_the_launch_naming_both(tmp_path):
    """A service that could not bind its port, because another one holds it, must not pass for
    ready on the other's answer (the suite once saw the planner answer at the sim's URL)."""
    import respx

    url = "http://127.0.0.1:9"
    with respx.mock(assert_all_called=True) as router:
        router.get(f"{url}/readyz").respond(200, json={"status": "ready", "service": "planner"})
        with pytest.raises(LaunchError, match=r"sim: http://127.0.0.1:9 is answered by the 'planner' service"):
            wait_ready([RunningService("sim", url, 0, tmp_path / "sim.log")], timeout_s=5)
