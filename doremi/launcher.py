"""``doremi up`` / ``doremi down``: the four services as uvicorn processes on loopback.

Each service runs in its own process group, so stopping it stops whatever it spawned. ``up``
waits until every ``/readyz`` answers 200, prints where the services are, and on Ctrl-C or
SIGTERM stops them all (SIGTERM, a grace period, then SIGKILL), leaving no process behind.
``up --detach`` records the processes in ``<state-dir>/services.json`` for ``down`` and ``status``.

Each start of a service writes a log of its own, ``<log-dir>/<name>-<UTC time>.log`` (JSON
lines, ``services/common/logs.py``). A service that exits is reported by the one line in which
it said why (``planner cannot start: PLANNER_BACKEND='bogus' is not a planner backend; valid:
...``, ``services/common/serve.py``), then where its log is; the traceback stays in the log.
"""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import httpx

from doremi.services import SERVICES, START_ORDER
from services.common.auth import is_loopback
from services.common.serve import CANNOT_START

DEFAULT_STATE_DIR = Path(".doremi")
STATE_FILE = "services.json"


class LaunchError(RuntimeError):
    pass


@dataclass
class RunningService:
    name: str
    url: str
    pid: int
    log_path: Path
    process: subprocess.Popen | None = field(default=None, repr=False)

    def to_json(self) -> dict:
        return {"name": self.name, "url": self.url, "pid": self.pid, "log": str(self.log_path)}


def port_is_free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError:
            return False
    return True


def free_port(host: str = "127.0.0.1") -> int:
    return free_ports(1, host)[0]


def free_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """``count`` distinct ports free on ``host`` now: every socket is held until all are drawn, so
    the kernel cannot hand one port out twice (drawn one by one and closed, two services could be
    given the same port, and the second would find the first answering on it)."""
    with contextlib.ExitStack() as held:
        socks = [held.enter_context(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) for _ in range(count)]
        for sock in socks:
            sock.bind((host, 0))
        return [sock.getsockname()[1] for sock in socks]


LOOPBACK_HOSTS = "127.0.0.1,localhost"
"""The Host values a service started on loopback serves (unless its ``*_TRUSTED_HOSTS`` says otherwise)."""


def service_urls(host: str, ports: Mapping[str, int]) -> dict[str, str]:
    return {name: f"http://{host}:{port}" for name, port in ports.items()}


def _service_env(name: str, host: str, ports: Mapping[str, int], extra_env: Mapping[str, str] | None) -> dict[str, str]:
    spec = SERVICES[name]
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "osmesa")
    # Thread pools size themselves at import; cap them before the process imports anything.
    threads = env.get(f"{spec.env_prefix}THREADS", "1")
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS"):
        env.setdefault(var, threads)
    env[f"{spec.env_prefix}HOST"] = host
    env[f"{spec.env_prefix}PORT"] = str(ports[name])
    if is_loopback(host):  # a web page's DNS rebinding reaches loopback too: serve loopback names only
        env.setdefault(f"{spec.env_prefix}TRUSTED_HOSTS", LOOPBACK_HOSTS)
    if name == "orchestrator":
        for other in ("planner", "detector", "sim"):
            if other in ports:
                env[f"ORCH_{other.upper()}_URL"] = f"http://{host}:{ports[other]}"
    env.update(extra_env or {})
    return env


def spawn(
    name: str, host: str, ports: Mapping[str, int], log_dir: Path, extra_env: Mapping[str, str] | None = None
) -> RunningService:
    spec = SERVICES[name]
    port = ports[name]
    if not port_is_free(host, port):
        raise LaunchError(f"{name}: port {port} on {host} is in use (choose another with --{name}-port)")
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{name}-{datetime.now(UTC):%Y%m%dT%H%M%S.%f}Z.log"
    cmd = [sys.executable, "-m", "services.common.serve", spec.factory]
    with open(log_path, "xb") as log:
        process = subprocess.Popen(
            cmd,
            env=_service_env(name, host, ports, extra_env),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    return RunningService(name, f"http://{host}:{port}", process.pid, log_path, process)


def wait_ready(services: Iterable[RunningService], timeout_s: float) -> dict[str, dict]:
    """Poll every ``/readyz`` until 200; raise with the log tail of a service that died or stalled."""
    pending = {s.name: s for s in services}
    info: dict[str, dict] = {}
    deadline = time.monotonic() + timeout_s
    last_reason: dict[str, str] = {}
    with httpx.Client(timeout=2.0) as client:
        while pending:
            for name, svc in list(pending.items()):
                if svc.process is not None and svc.process.poll() is not None:
                    raise LaunchError(exit_report(svc))
                try:
                    response = client.get(f"{svc.url}/readyz")
                except httpx.HTTPError as exc:
                    last_reason[name] = f"not answering ({type(exc).__name__})"
                    continue
                if response.status_code == 200:
                    answer = response.json()
                    if answer.get("service") != name:  # its port was taken before it could bind it
                        raise LaunchError(
                            f"{name}: {svc.url} is answered by the {answer.get('service')!r} service, not by "
                            f"{name}; give {name} a free port (log: {svc.log_path})"
                        )
                    info[name] = answer
                    del pending[name]
                    continue
                problem = response.json() if response.headers.get("content-type", "").endswith("json") else {}
                last_reason[name] = problem.get("detail", response.text)
                if problem.get("extensions", {}).get("load_failed"):
                    raise LaunchError(f"{name}: {last_reason[name]} (log: {svc.log_path})")
            if not pending:
                break
            if time.monotonic() > deadline:
                details = "; ".join(f"{n}: {last_reason.get(n, 'no answer')}" for n in pending)
                raise LaunchError(f"not ready after {timeout_s:.0f} s: {details}")
            time.sleep(0.1)
    return info


def stop(services: Iterable[RunningService], grace_s: float = 10.0) -> None:
    """SIGTERM each process group, wait up to ``grace_s``, then SIGKILL what is left."""
    services = list(services)
    for svc in services:
        _signal_group(svc.pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for svc in services:
        while _alive(svc) and time.monotonic() < deadline:
            time.sleep(0.05)
        if _alive(svc):
            _signal_group(svc.pid, signal.SIGKILL)
        if svc.process is not None:
            try:
                svc.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass


def _alive(svc: RunningService) -> bool:
    if svc.process is not None:
        return svc.process.poll() is None
    try:
        os.kill(svc.pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return not _is_zombie(svc.pid)


def _is_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def _signal_group(pid: int, sig: signal.Signals) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def exit_report(svc: RunningService) -> str:
    """Why a service exited: the line it said so in (first), then its exit code and its log;
    without such a line, the log's tail."""
    code = svc.process.returncode if svc.process is not None else None
    try:
        lines = svc.log_path.read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    reasons = [line for line in lines if line.startswith(f"{svc.name}{CANNOT_START}")]
    if reasons:
        return f"{reasons[-1]}\n({svc.name} exited with code {code}; traceback in {svc.log_path})"
    return f"{svc.name} exited with code {code} (log: {svc.log_path}):\n{_tail(svc.log_path)}"


def _tail(path: Path, lines: int = 30) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


class ServiceGroup:
    """Start some services on loopback, wait for them, stop them on exit.

    Used by ``doremi up`` and by commands that need services when no URLs are configured
    (``doremi run``, ``doremi sim demo``): ``with ServiceGroup(["sim"]) as group: group.urls["sim"]``.
    Ports default to free ephemeral ones. ``peer_ports`` are services running elsewhere on ``host``
    (started by another ``doremi up --only``): the orchestrator started here is pointed at them.
    """

    def __init__(
        self,
        names: Iterable[str],
        *,
        host: str = "127.0.0.1",
        ports: Mapping[str, int] | None = None,
        log_dir: Path | None = None,
        ready_timeout_s: float = 60.0,
        extra_env: Mapping[str, Mapping[str, str]] | None = None,
        peer_ports: Mapping[str, int] | None = None,
    ) -> None:
        self.names = [n for n in START_ORDER if n in set(names)]
        unknown = set(names) - set(SERVICES)
        if unknown:
            raise LaunchError(f"unknown services {sorted(unknown)}; valid: {', '.join(START_ORDER)}")
        self.host = host
        given = {n: p for n, p in (ports or {}).items() if n in self.names and p}
        drawn = iter(free_ports(len(self.names) - len(given), host))
        self.ports = {n: given.get(n) or next(drawn) for n in self.names}
        self.peer_ports = {n: p for n, p in (peer_ports or {}).items() if n not in self.ports}
        self.log_dir = log_dir or DEFAULT_STATE_DIR / "logs"
        self.ready_timeout_s = ready_timeout_s
        self.extra_env = extra_env or {}
        self.running: list[RunningService] = []
        self.ready_info: dict[str, dict] = {}

    @property
    def urls(self) -> dict[str, str]:
        return service_urls(self.host, self.ports)

    def start(self) -> "ServiceGroup":
        try:
            for name in self.names:
                self.running.append(
                    spawn(name, self.host, {**self.peer_ports, **self.ports}, self.log_dir, self.extra_env.get(name))
                )
            self.ready_info = wait_ready(self.running, self.ready_timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        stop(self.running)
        self.running = []

    def __enter__(self) -> "ServiceGroup":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


# ---------------------------------------------------------------------------------------------
# CLI


def register(subparsers) -> None:
    up = subparsers.add_parser("up", help="start the four services on loopback and wait until they are ready")
    up.add_argument("--host", default="127.0.0.1")
    for name in START_ORDER:
        up.add_argument(
            f"--{name}-port",
            type=int,
            default=None,
            help=f"default {SERVICES[name].default_port}; with --only, a port given for a service not started "
            "is where the orchestrator finds it",
        )
    up.add_argument("--only", default=",".join(START_ORDER), help="comma-separated subset of services to start")
    up.add_argument("--detach", action="store_true", help="start in the background; stop with `doremi down`")
    up.add_argument("--state-dir", type=Path, default=DEFAULT_STATE_DIR, help="where logs and the process record go")
    up.add_argument("--ready-timeout", type=float, default=120.0, help="seconds to wait for every /readyz")
    up.set_defaults(func=cmd_up)

    down = subparsers.add_parser("down", help="stop services started with `doremi up --detach`")
    down.add_argument("--state-dir", type=Path, default=DEFAULT_STATE_DIR)
    down.set_defaults(func=cmd_down)

    status = subparsers.add_parser(
        "status", help="what `doremi up --detach` is running: each service, its URL, pid and /readyz state"
    )
    status.add_argument("--state-dir", type=Path, default=DEFAULT_STATE_DIR)
    status.add_argument("--json", action="store_true", help="print the services as JSON")
    status.set_defaults(func=cmd_status)


def cmd_up(args) -> int:
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    state_file = args.state_dir / STATE_FILE
    if (
        args.detach
        and state_file.exists()
        and any(_pid_alive(s["pid"]) for s in json.loads(state_file.read_text())["services"])
    ):
        print(f"services already running (see {state_file}); run `doremi down` first", file=sys.stderr)
        return 1
    given = {name: port for name in START_ORDER if (port := getattr(args, f"{name}_port")) is not None}
    ports = {name: given.get(name, SERVICES[name].default_port) for name in START_ORDER}
    group = ServiceGroup(
        names,
        host=args.host,
        ports=ports,
        log_dir=args.state_dir / "logs",
        ready_timeout_s=args.ready_timeout,
        peer_ports={name: port for name, port in given.items() if name not in names},
    )

    stopping = False

    def _on_signal(signum, frame):  # noqa: ARG001
        nonlocal stopping
        stopping = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _on_signal)
    started = time.monotonic()
    try:
        try:
            group.start()
        except LaunchError as exc:
            print(f"doremi up failed: {exc}", file=sys.stderr)
            return 1
        print(f"ready in {time.monotonic() - started:.1f} s:")
        for svc in group.running:
            info = group.ready_info.get(svc.name, {})
            extra = ", ".join(f"{k}={v}" for k, v in info.items() if k not in ("status", "service"))
            print(f"  {svc.name:<12} {svc.url}  pid {svc.pid}  {extra}")
        print(f"logs: {group.log_dir}")
        if args.detach:
            args.state_dir.mkdir(parents=True, exist_ok=True)
            state_file.write_text(json.dumps({"services": [s.to_json() for s in group.running]}, indent=2))
            print(f"detached; stop with `doremi down --state-dir {args.state_dir}`")
            group.running = []  # keep them running past this process
            return 0
        print("press Ctrl-C to stop")
        while True:
            for svc in group.running:
                if svc.process is not None and svc.process.poll() is not None:
                    print(f"{exit_report(svc)}\nstopping the others", file=sys.stderr)
                    return 1
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("stopping...")
        return 0
    finally:
        group.stop()
        signal.signal(signal.SIGTERM, previous)


def cmd_down(args) -> int:
    state_file = args.state_dir / STATE_FILE
    if not state_file.exists():
        print(f"nothing to stop: no {state_file}")
        return 0
    recorded = json.loads(state_file.read_text())["services"]
    services = [RunningService(s["name"], s["url"], s["pid"], Path(s["log"])) for s in recorded]
    stop(services)
    left = [s.name for s in services if _pid_alive(s.pid)]
    state_file.unlink()
    if left:
        print(f"could not stop: {', '.join(left)}", file=sys.stderr)
        return 1
    print(f"stopped {', '.join(s.name for s in services)}")
    return 0


def cmd_status(args) -> int:
    """0 when every recorded service is alive and ready; 1 when none is recorded or one is not."""
    state_file = args.state_dir / STATE_FILE
    if not state_file.exists():
        print(f"no detached services: no {state_file} (start them with `doremi up --detach`)")
        return 1
    rows = [{**s, **service_state(s["url"], s["pid"])} for s in json.loads(state_file.read_text())["services"]]
    if args.json:
        print(json.dumps({"state_file": str(state_file), "services": rows}, indent=2))
    else:
        for row in rows:
            state = f"{row['state']}: {row['detail']}" if row["detail"] else row["state"]
            print(f"  {row['name']:<12} {row['url']}  pid {row['pid']}  {state}  log {row['log']}")
    return 0 if all(row["state"] == "ready" for row in rows) else 1


def service_state(url: str, pid: int) -> dict[str, str]:
    """``state``: ready, not ready (its /readyz reason), not answering, or exited; ``detail`` the reason."""
    if not _pid_alive(pid):
        return {"state": "exited", "detail": f"pid {pid} is not running"}
    try:
        response = httpx.get(f"{url}/readyz", timeout=2.0)
    except httpx.HTTPError as exc:
        return {"state": "not answering", "detail": type(exc).__name__}
    if response.status_code == 200:
        return {"state": "ready", "detail": ""}
    problem = response.json() if response.headers.get("content-type", "").endswith("json") else {}
    return {"state": "not ready", "detail": str(problem.get("detail", response.text))[:200]}


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return not _is_zombie(pid)
