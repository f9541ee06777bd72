"""The session manager: open, find and close isolated sessions, at most ``max_sessions`` at once."""

import logging
import secrets
import threading
import time

from schemas.tasks import TaskSpec
from services.sim.config import SimSettings
from services.sim.scenes import SCENES
from services.sim.session import Session

log = logging.getLogger("doremi.sim")


class SessionNotFound(KeyError):
    pass


class TooManySessions(RuntimeError):
    pass


class SessionManager:
    def __init__(self, settings: SimSettings) -> None:
        self.settings = settings
        self._sessions: dict[str, Session] = {}
        self._owners: dict[str, str | None] = {}  # session id → the client that opened it
        self._lock = threading.Lock()

    def create(self, spec: TaskSpec, owner: str | None = None) -> Session:
        """Build the scene (blocking: call off the event loop); raises SceneError for a bad spec.
        The session is ``owner``'s (the client's token name; None without tokens): only it may use it."""
        with self._lock:
            if len(self._sessions) >= self.settings.max_sessions:
                raise TooManySessions(
                    f"{len(self._sessions)} sessions are open (max_sessions={self.settings.max_sessions})"
                )
        factory = SCENES.resolve(spec.scene)
        scene = factory(spec, physics_dt=self.settings.physics_dt_s, control_dt=self.settings.control_dt_s)
        session = Session(secrets.token_hex(8), scene)
        with self._lock:
            if len(self._sessions) >= self.settings.max_sessions:
                raise TooManySessions(
                    f"{len(self._sessions)} sessions are open (max_sessions={self.settings.max_sessions})"
                )
            self._sessions[session.id] = session
            self._owners[session.id] = owner
        return session

    def _owned(self, session_id: str, owner: str | None) -> bool:
        return session_id in self._sessions and self._owners.get(session_id) == owner

    def get(self, session_id: str, owner: str | None = None) -> Session:
        """``owner``'s session; another client's is not found (its id tells that client nothing)."""
        with self._lock:
            session = self._sessions.get(session_id) if self._owned(session_id, owner) else None
        if session is None:
            raise SessionNotFound(session_id)
        session.touch()
        return session

    def reap_expired(self) -> list[str]:
        """Close sessions whose lease ran out: untouched for ``session_lease_s`` (their owner died or
        stopped stepping them without closing). The one rule, run by the reaper and before each open."""
        deadline = time.monotonic() - self.settings.session_lease_s
        with self._lock:
            stale = [s for s in self._sessions.values() if s.last_used < deadline]
            for session in stale:
                del self._sessions[session.id]
                self._owners.pop(session.id, None)
        for session in stale:
            log.warning("closing session %s: its lease of %.0f s ran out", session.id, self.settings.session_lease_s)
            session.close()
        return [s.id for s in stale]

    def ids(self, owner: str | None = None) -> list[str]:
        """The ids of ``owner``'s open sessions."""
        with self._lock:
            return [sid for sid in self._sessions if self._owners.get(sid) == owner]

    def remove(self, session_id: str, owner: str | None = None) -> Session:
        with self._lock:
            session = self._sessions.pop(session_id, None) if self._owned(session_id, owner) else None
            if session is not None:
                del self._owners[session_id]
        if session is None:
            raise SessionNotFound(session_id)
        session.close()
        return session

    def close_all(self) -> list[str]:
        with self._lock:
            sessions, self._sessions, self._owners = list(self._sessions.values()), {}, {}
        for session in sessions:
            session.close()
        return [s.id for s in sessions]
