"""The sim gives memory back: 100 frame requests of varied sizes (64–1024 px) and joined views (1–4)
over 5 sessions leave a real sim process's RSS (read from /proc) within RSS_BOUND_MB of its
baseline once the sessions are closed (docs/design.md "Failure and resource bounds"). Without the
bounded renderer cache and the heap release, 30 sizes at 1024 px kept 1.5 GB."""

from pathlib import Path

import httpx
import pytest

from doremi.launcher import ServiceGroup

RSS_BOUND_MB = 150
SIZES = (64, 128, 200, 256, 320, 400, 512, 640, 800, 1024)
STACK = {"task": "stack_in_order", "params": {"blocks": ["blue", "red", "green"]}, "seed": 3}


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def open_session(client: httpx.Client) -> str:
    response = client.post("/v1/sessions", json=STACK)
    assert response.status_code == 201, response.text
    return response.json()["session_id"]


@pytest.mark.slow
def test_frames_of_varied_sizes_and_views_leave_rss_near_its_baseline(tmp_path):
    with ServiceGroup(["sim"], log_dir=tmp_path, ready_timeout_s=120) as group:
        pid = group.running[0].pid
        with httpx.Client(base_url=group.urls["sim"], timeout=120) as client:
            warm = open_session(client)  # the first session and frame load what every later one shares
            assert client.get(f"/v1/sessions/{warm}/frame", params={"width": 64, "height": 64}).status_code == 200
            assert client.delete(f"/v1/sessions/{warm}").status_code == 204
            baseline = rss_mb(pid)
            sessions = [open_session(client) for _ in range(5)]
            peak = baseline
            for i in range(100):
                size, views = SIZES[i % len(SIZES)], 1 + (i // len(SIZES)) % 4
                params = {"width": size, "height": SIZES[(i + 3) % len(SIZES)], "camera": "+".join(["front"] * views)}
                response = client.get(f"/v1/sessions/{sessions[i % 5]}/frame", params=params)
                assert response.status_code == 200, response.text
                peak = max(peak, rss_mb(pid))
            for sid in sessions:
                assert client.delete(f"/v1/sessions/{sid}").status_code == 204
            after = rss_mb(pid)
    print(f"sim RSS: baseline {baseline:.0f} MB, peak {peak:.0f} MB, after closing {after:.0f} MB")
    assert after - baseline <= RSS_BOUND_MB, (baseline, peak, after)
