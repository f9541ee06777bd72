"""`doremi eval --ray-address`: a small suite on a local Ray head (127.0.0.1, two CPUs) gives the
same per-episode results as the local pool (`--workers 2`) for the same seeds."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from doremi.cli import main as run_cli
from doremi.launcher import free_port
from evaluation.report import load_results, records_of

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install -e '.[ray]')")

ROOT = Path(__file__).resolve().parents[2]
# Wall-clock measures differ from run to run on any runner; everything else must be identical.
WALL_CLOCK = {"wall_time_s", "abort_latencies_s", "abort_latency_s"}
SUITE = ["--suite", "table8", "--seeds", "1", "--episodes", "2", "--max-levels", "1"]
STACK = ["--planner-backend", "symbolic", "--detector-mode", "oracle"]


def without_wall_clock(value):
    if isinstance(value, dict):
        return {k: without_wall_clock(v) for k, v in value.items() if k not in WALL_CLOCK}
    if isinstance(value, list):
        return [without_wall_clock(v) for v in value]
    return value


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    """A Ray head on 127.0.0.1 (two CPUs, no dashboard), in the foreground of its own process
    group, stopped by that group's id; its workers import this checkout."""
    port = free_port()
    temp = tmp_path_factory.mktemp("ray")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen(
        [
            str(Path(sys.executable).with_name("ray")),
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            f"--temp-dir={temp}",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=(temp / "head.log").open("wb"),
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while subprocess.run(
            [str(Path(sys.executable).with_name("ray")), "status", f"--address={address}"],
            env=env,
            capture_output=True,
        ).returncode:
            assert head.poll() is None, (temp / "head.log").read_text()[-2000:]
            assert time.monotonic() < deadline, "the Ray head did not come up in 120 s"
            time.sleep(1)
        yield address
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(10)


@pytest.mark.slow
def test_eval_through_a_local_ray_head_matches_the_local_pool(ray_head, tmp_path):
    assert run_cli(["eval", *SUITE, *STACK, "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    assert run_cli(["eval", *SUITE, *STACK, "--out", str(tmp_path / "ray"), "--ray-address", ray_head]) == 0
    pool = records_of(load_results(tmp_path / "pool"))
    on_ray = records_of(load_results(tmp_path / "ray"))
    assert len(pool) == len(on_ray) >= 6
    assert all(r.error is None for r in on_ray), [r.error for r in on_ray if r.error]
    assert [r.seed for r in on_ray] == [r.seed for r in pool]
    for a, b in zip(pool, on_ray):
        assert without_wall_clock(a.result) == without_wall_clock(b.result), (a.policy, a.seed)
        assert a.task == b.task
    assert any(r.result["steps"] for r in on_ray), "the episodes ran"
