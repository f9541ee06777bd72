"""A real orchestrator (uvicorn on a free loopback port, the real planner, detector and sim in its
process) and a real headless Chromium driven by selenium. Skipped only where Chromium or its
driver is not installed (``scripts/setup.sh`` installs both when run as root, as CI does)."""

import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextmanager
def serving(tmp_path_factory, name: str, env: dict[str, str] | None = None) -> Iterator[str]:
    """``tests/browser/serve_dashboard.py`` on a free port, ``env`` added to its environment; its URL."""
    port = free_port()
    db = tmp_path_factory.mktemp(name) / "orchestrator.sqlite3"
    log = (tmp_path_factory.getbasetemp() / f"{name}.log").open("w")
    process = subprocess.Popen(
        [sys.executable, "-m", "tests.browser.serve_dashboard", str(port), str(db)],
        cwd=REPO,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, **(env or {})},
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"the orchestrator exited ({process.returncode}); see {log.name}")
            try:
                if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"the orchestrator was not ready in 120 s; see {log.name}")
            time.sleep(0.2)
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()


@pytest.fixture(scope="session")
def orchestrator_url(tmp_path_factory):
    with serving(tmp_path_factory, "orchestrator") as url:
        yield url


@pytest.fixture(scope="session")
def browser():
    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip("Chromium and chromedriver are not installed (apt-get install chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    try:
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="session")
def screenshots(tmp_path_factory) -> Path:
    """Where the tests save what the page looked like (look at them after a change to the page)."""
    return tmp_path_factory.mktemp("screenshots")
