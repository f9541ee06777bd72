"""Bearer tokens: which client is calling a service's ``/v1`` routes (docs/design.md "Security").

A service's ``*_TOKENS`` (or the secret file ``*_TOKENS_FILE``) lists the clients it accepts as
``client:token`` entries, separated by commas or newlines. With a list, every ``/v1`` request
needs ``Authorization: Bearer <token>`` of one of them (else a 401 problem) and is made on
behalf of that client's name (``request.state.client``): the orchestrator binds tasks to it and
the sim binds sessions to it, so one client never sees another's. Without a list no token is
asked for and ``request.state.client`` is None (loopback development; the orchestrator refuses
to listen beyond loopback without one, ``orchestrator/config.py``).

The orchestrator calls the other services with its own entry of their lists
(``ORCH_SERVICE_TOKEN`` / ``ORCH_SERVICE_TOKEN_FILE``): one secret file serves both ends.
"""

import hmac
import ipaddress
import os
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from services.common.errors import ServiceError
from services.common.settings import SettingsError

bearer = HTTPBearer(
    auto_error=False,
    description="A token of the service's `*_TOKENS` list (`client:token` entries); needed only when it has one.",
)

LOOPBACK_NAMES = frozenset({"localhost"})


class Credentials:
    """The ``client:token`` entries a service accepts; looks a token up in constant time per entry."""

    def __init__(self, entries: dict[str, str]) -> None:
        self._entries = [(client, token.encode()) for client, token in entries.items()]

    def __bool__(self) -> bool:
        return bool(self._entries)

    def client(self, token: str | None) -> str | None:
        """The name of the client whose token this is, or None."""
        if token is None:
            return None
        given = token.encode()
        found = None
        for client, expected in self._entries:
            if hmac.compare_digest(given, expected):
                found = client
        return found


def parse_entries(text: str, variable: str) -> dict[str, str]:
    """``client:token`` entries (commas or newlines between them) → {client: token}; a malformed
    entry raises :class:`SettingsError` naming ``variable`` (never the token)."""
    entries: dict[str, str] = {}
    for n, raw in enumerate(text.replace(",", "\n").splitlines(), start=1):
        entry = raw.strip()
        if not entry or entry.startswith("#"):
            continue
        client, sep, token = entry.partition(":")
        client, token = client.strip(), token.strip()
        if not sep or not client or not token:
            raise SettingsError(f"{variable}: entry {n} is not 'client:token'")
        if len(token) < 16:
            raise SettingsError(f"{variable}: the token of client {client!r} is shorter than 16 characters")
        if client in entries:
            raise SettingsError(f"{variable}: client {client!r} is listed twice")
        entries[client] = token
    return entries


def read_secret(value: str | None, file: str | None, variable: str) -> str | None:
    """The value of a secret given either inline (``variable``) or as a file (``variable_FILE``)."""
    if value is not None and file is not None:
        raise SettingsError(f"{variable} and {variable}_FILE are both set; give one")
    if file is None:
        return value
    try:
        return Path(file).read_text()
    except OSError as exc:
        raise SettingsError(f"{variable}_FILE={file!r}: cannot read it ({exc.strerror})") from None


CLIENT_TOKEN_ENV = "DOREMI_TOKEN"


def client_headers(environ: dict[str, str] | None = None) -> dict[str, str]:
    """The ``Authorization`` header a command-line client sends to a service it was pointed at
    (``--planner-url``, ``--sim-url``): the token of ``DOREMI_TOKEN`` or the file named by
    ``DOREMI_TOKEN_FILE``; none when neither is set (a service without a token list)."""
    environ = os.environ if environ is None else environ
    token = read_secret(environ.get(CLIENT_TOKEN_ENV), environ.get(f"{CLIENT_TOKEN_ENV}_FILE"), CLIENT_TOKEN_ENV)
    token = token.strip() if token else ""
    return {"Authorization": f"Bearer {token}"} if token else {}


def is_loopback(host: str) -> bool:
    """Whether a bind address reaches only this machine (``127.0.0.0/8``, ``::1``, ``localhost``)."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


async def authenticate(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]
) -> str | None:
    """FastAPI dependency of every ``/v1`` route: the calling client's name (None without tokens),
    also put on ``request.state.client``; a 401 problem for a missing or unknown token."""
    accepted: Credentials = request.app.state.credentials
    if not accepted:
        request.state.client = None
        return None
    client = accepted.client(credentials.credentials if credentials is not None else None)
    if client is None:
        reason = (
            "no bearer token was sent" if credentials is None else "the bearer token is not one this service accepts"
        )
        raise ServiceError(
            401,
            "Unauthorized",
            f"{reason}; send 'Authorization: Bearer <token>'",
            headers={"WWW-Authenticate": 'Bearer realm="doremi"'},
        )
    request.state.client = client
    return client


def credentials_of(settings) -> Credentials:
    """The clients a service's settings accept (``*_TOKENS`` or ``*_TOKENS_FILE``)."""
    prefix = settings.model_config.get("env_prefix", "")
    inline = settings.tokens.get_secret_value() if settings.tokens is not None else None
    text = read_secret(inline, settings.tokens_file, f"{prefix}TOKENS")
    return Credentials(parse_entries(text, f"{prefix}TOKENS") if text is not None else {})


def trusted_hosts_of(settings) -> list[str]:
    return [host.strip() for host in settings.trusted_hosts.split(",") if host.strip()] or ["*"]
