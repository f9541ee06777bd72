"""A local OpenAI-compatible server for a model folder: ``transformers serve`` (the pinned
transformers, ``transformers[serving]``) as a subprocess on 127.0.0.1, for the test suite and the
agreement benchmark to plan through the ``openai`` backend against a real server.

    with TransformersServe(folder, threads=1) as server:
        settings = PlannerSettings(backend="openai", openai_base_url=server.base_url, openai_model=server.model)
        ...
        server.completions()  # the completions it answered so far, read from its access log

Offline: the folder holds the weights, the tokenizer and (for chat completions) a chat template.
"""

import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

_ANSWERED = re.compile(r'"POST /v1/(chat/completions|completions) HTTP/1\.1" 200')


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


class ServerStartError(RuntimeError):
    """The server exited or did not answer ``/health`` in time; carries the end of its log."""


class TransformersServe:
    def __init__(self, folder: Path, *, threads: int = 1, start_timeout_s: float = 240.0) -> None:
        self.folder = Path(folder)
        self.threads = threads
        self.start_timeout_s = start_timeout_s
        self.port = free_port()
        self.base_url = f"http://127.0.0.1:{self.port}/v1"
        self.model = str(self.folder)
        """The model id the server answers under (the folder it preloaded)."""
        self.log_path = Path(tempfile.mkstemp(prefix="transformers-serve-", suffix=".log")[1])
        self._process: subprocess.Popen | None = None

    def command(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "transformers.cli.transformers",
            "serve",
            str(self.folder),
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--device",
            "cpu",
            "--log-level",
            "info",
        ]

    def start(self) -> "TransformersServe":
        threads = str(self.threads)
        env = {**os.environ, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads, "HF_HUB_OFFLINE": "1"}
        with self.log_path.open("wb") as log:
            self._process = subprocess.Popen(
                self.command(), stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
            )
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                raise ServerStartError(f"transformers serve exited with {self._process.returncode}:\n{self.log()}")
            try:
                if httpx.get(f"http://127.0.0.1:{self.port}/health", timeout=2.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.5)
        self.stop()
        raise ServerStartError(
            f"transformers serve did not answer /health in {self.start_timeout_s:g} s:\n{self.log()}"
        )

    def log(self, last_chars: int = 4000) -> str:
        return self.log_path.read_text(errors="replace")[-last_chars:]

    def completions(self) -> int:
        """Chat and text completions the server answered with 200 so far (its access log)."""
        return len(_ANSWERED.findall(self.log_path.read_text(errors="replace")))

    def stop(self) -> None:
        if self._process is not None and self._process.poll() is None:
            os.killpg(self._process.pid, signal.SIGTERM)
            try:
                self._process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(self._process.pid, signal.SIGKILL)
                self._process.wait()
        self._process = None

    def __enter__(self) -> "TransformersServe":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
        self.log_path.unlink(missing_ok=True)
