"""Does a watching dashboard slow the monitor? Realtime stacking episodes with drops run through a
real orchestrator (uvicorn on loopback, the real planner, compact detector and sim in its process:
``tests/browser/serve_dashboard.py``), alternately

- with no page open;
- with the page's requests made by a client in this process (each task's event stream, a GET of
  every frame a tick names, the task list every second): the orchestrator's side of a watching
  page, without a browser burning CPU on the same machine;
- (8 at once only) with the dashboard open in a headless Chromium on this machine, reloaded every
  3 s: the page's responsiveness, load to a rendered task list and to a first frame, and its
  frame and task-list fetch times (Resource Timing).

one episode at a time and 8 at once. Reported: the monitor's tick lateness and period jitter
(from the ``detector_tick`` events' ``lateness_s``, as benchmarks/orchestrator_realtime.py computes
them from the recorder), missed ticks, abort latency, and the watchers' fetch times.

    .venv/bin/python benchmarks/dashboard_load.py [--episodes 6] [--concurrent 8] [--rounds 2] [--drop-p 0.5]
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(Path(__file__).resolve().parent), str(REPO)]
from orchestrator_realtime import percentile  # noqa: E402

from tests.browser.conftest import free_port  # noqa: E402

STACK = "Stack blocks in the order of blue, red, and green"


def start_orchestrator(port: int, db: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    process = subprocess.Popen(
        [sys.executable, "-m", "tests.browser.serve_dashboard", str(port), str(db)],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return process
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    process.kill()
    raise RuntimeError("the orchestrator was not ready in 180 s")


def start_browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        options.add_argument(argument)
    return webdriver.Chrome(options=options, service=Service(shutil.which("chromedriver")))


class Page:
    """The dashboard in Chromium: opened on a task, timed to its list and first frame."""

    def __init__(self, driver, url: str) -> None:
        self.driver, self.url = driver, url
        self.loads: list[float] = []  # navigation to the task list rendered with every running task
        self.first_frames: list[float] = []  # navigation to the first judged frame shown
        self.frame_fetches: list[float] = []
        self.list_fetches: list[float] = []

    def open(self, task_id: str, rows: int) -> None:
        self.collect()
        start = time.perf_counter()
        self.driver.get(f"{self.url}/#/tasks/{task_id}")
        listed = framed = None
        deadline = start + 30
        while (listed is None or framed is None) and time.perf_counter() < deadline:
            state = self.driver.execute_script(
                "return [document.querySelectorAll('#tasks tbody tr').length,"
                " document.querySelector('#frame') && document.querySelector('#frame').dataset.frame];"
            )
            now = time.perf_counter()
            if listed is None and state[0] >= rows:
                listed = now - start
            if framed is None and state[1] is not None:
                framed = now - start
            time.sleep(0.01)
        if listed is not None:
            self.loads.append(listed)
        if framed is not None:
            self.first_frames.append(framed)

    def collect(self) -> None:
        """The page's fetch times so far (Resource Timing), before it navigates away."""
        entries = self.driver.execute_script(
            "return performance.getEntriesByType('resource').map(e => [e.name, e.duration]);"
        )
        self.frame_fetches += [d / 1000 for name, d in entries if "/frames/" in name]
        self.list_fetches += [d / 1000 for name, d in entries if "/v1/tasks?" in name]


class Watcher:
    """What an open page asks of the orchestrator, without a browser's own CPU on this machine:
    each task's event stream, a GET of every frame a tick names, the task list every second."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.frame_fetches: list[float] = []
        self.list_fetches: list[float] = []
        self.threads: list[threading.Thread] = []
        self.stop = threading.Event()

    def watch(self, task_ids: list[str]) -> None:
        self.stop.clear()
        self.threads = [threading.Thread(target=self._follow, args=(task_id,)) for task_id in task_ids]
        self.threads.append(threading.Thread(target=self._poll_list))
        for thread in self.threads:
            thread.start()

    def join(self) -> None:
        self.stop.set()
        for thread in self.threads:
            thread.join(timeout=30)

    def _follow(self, task_id: str) -> None:
        with httpx.Client(base_url=self.url, timeout=30) as client:
            with client.stream("GET", f"/v1/tasks/{task_id}/events") as stream:
                for line in stream.iter_lines():
                    if not line.startswith("data: "):
                        continue
                    event = json.loads(line[6:])
                    if event["kind"] == "detector_tick" and "frame" in event["data"]:
                        start = time.perf_counter()
                        client.get(f"/v1/tasks/{task_id}/frames/{event['data']['frame']}").raise_for_status()
                        self.frame_fetches.append(time.perf_counter() - start)

    def _poll_list(self) -> None:
        with httpx.Client(base_url=self.url, timeout=30) as client:
            while not self.stop.wait(1.0):
                start = time.perf_counter()
                client.get("/v1/tasks?limit=50").raise_for_status()
                self.list_fetches.append(time.perf_counter() - start)


def run_round(client: httpx.Client, seeds: list[int], args, page: "Page | Watcher | None") -> list[dict]:
    body = {
        "task": "stack_in_order",
        "instruction": STACK,
        "clock": "realtime",
        "detector": "service",
        "disturbances": {"drop_p": args.drop_p},
    }
    ids = [client.post("/v1/tasks", json={**body, "seed": seed}).json()["id"] for seed in seeds]
    if isinstance(page, Watcher):
        page.watch(ids)
    elif page is not None:
        page.open(ids[0], len(ids))
    reopened = time.monotonic()
    while True:
        records = [client.get(f"/v1/tasks/{task_id}").json() for task_id in ids]
        if all(r["status"] not in ("queued", "running") for r in records):
            break
        if isinstance(page, Page) and time.monotonic() - reopened > 3:
            page.open(ids[0], len(ids))  # a person reloading the page while the episodes run
            reopened = time.monotonic()
        time.sleep(0.25)
    if isinstance(page, Watcher):
        page.join()
    elif page is not None:
        page.collect()
    for record in records:
        lines = client.get(f"/v1/tasks/{record['id']}/events").text.split("\n")
        record["events"] = [json.loads(line[6:]) for line in lines if line.startswith("data: ")]
    return records


def summarise(name: str, records: list[dict], page: "Page | Watcher | None", wall_s: float) -> dict:
    lateness, jitter, aborts, missed, violations, successes = [], [], [], 0, 0, 0
    for record in records:
        ticks = [e["data"] for e in record["events"] if e["kind"] == "detector_tick" and "lateness_s" in e["data"]]
        lateness += [t["lateness_s"] for t in ticks]
        jitter += [abs(b["lateness_s"] - a["lateness_s"]) for a, b in zip(ticks, ticks[1:]) if a["step"] == b["step"]]
        result = record["result"] or {}
        aborts += result.get("abort_latencies_s", [])
        missed += result.get("missed_ticks", 0)
        violations += len(result.get("violations", []))
        successes += bool(result.get("success"))
    ms = lambda xs, q: percentile(xs, q) * 1000  # noqa: E731
    row = {
        "scenario": name,
        "episodes": len(records),
        "successes": successes,
        "wall_s": round(wall_s, 1),
        "ticks": len(lateness),
        "missed": missed,
        "violations": violations,
        "lateness_p50_ms": round(ms(lateness, 0.5), 2),
        "lateness_p99_ms": round(ms(lateness, 0.99), 2),
        "jitter_p50_ms": round(ms(jitter, 0.5), 2),
        "jitter_p99_ms": round(ms(jitter, 0.99), 2),
        "abort_p50_ms": round(ms(aborts, 0.5), 2),
        "abort_max_ms": round(max(aborts) * 1000, 2) if aborts else None,
        "aborts": len(aborts),
    }
    if isinstance(page, Page):
        row |= {
            "page_list_p50_ms": round(ms(page.loads, 0.5), 1),
            "page_list_max_ms": round(max(page.loads, default=float("nan")) * 1000, 1),
            "page_first_frame_p50_ms": round(ms(page.first_frames, 0.5), 1),
            "page_loads": len(page.loads),
        }
    if page is not None:
        row |= {
            "frame_fetch_p50_ms": round(ms(page.frame_fetches, 0.5), 1),
            "frame_fetch_p99_ms": round(ms(page.frame_fetches, 0.99), 1),
            "frame_fetches": len(page.frame_fetches),
            "list_fetch_p50_ms": round(ms(page.list_fetches, 0.5), 1),
            "list_fetch_p99_ms": round(ms(page.list_fetches, 0.99), 1),
        }
    print(json.dumps(row), flush=True)
    return row


def main(args: argparse.Namespace) -> None:
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        server = start_orchestrator(port, Path(tmp) / "orchestrator.sqlite3")
        url = f"http://127.0.0.1:{port}"
        driver = start_browser()
        try:
            with httpx.Client(base_url=url, timeout=30) as client:
                # The watchers alternate round by round on the same seeds, so a change in the
                # machine's load (it is shared) falls on each alike.
                for concurrent, rounds, kinds in (
                    (1, args.episodes, ("no page", "page's requests")),
                    (args.concurrent, args.rounds, ("no page", "page's requests", "Chromium page")),
                ):
                    watchers = {"no page": None, "page's requests": Watcher(url), "Chromium page": Page(driver, url)}
                    records = {kind: [] for kind in kinds}
                    wall = dict.fromkeys(kinds, 0.0)
                    for index in range(rounds):
                        seeds = list(range(index * concurrent, (index + 1) * concurrent))
                        for kind in kinds:
                            driver.get("about:blank")
                            start = time.perf_counter()
                            records[kind] += run_round(client, seeds, args, watchers[kind])
                            wall[kind] += time.perf_counter() - start
                    for kind in kinds:
                        summarise(f"{concurrent} at a time, {kind}", records[kind], watchers[kind], wall[kind])
        finally:
            driver.quit()
            server.terminate()
            server.wait(timeout=15)
    print(
        f"machine: {platform.machine()} {os.cpu_count()} CPU(s), load average {os.getloadavg()[0]:.1f}; "
        f"python {platform.python_version()}"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6, help="episodes one at a time, per scenario")
    parser.add_argument("--concurrent", type=int, default=8, help="episodes at once in the concurrent scenarios")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of --concurrent episodes, per scenario")
    parser.add_argument("--drop-p", type=float, default=0.5)
    main(parser.parse_args())
