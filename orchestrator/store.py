"""SQLite persistence of tasks, episode results and the event log (the embedded default).

Writes go through one connection used only from one worker thread: they run off the event loop
and are serialised, so no two writers ever meet. The API's point reads (a task, the task list, a
frame: indexed lookups of well under a millisecond) run on a second, read-only connection on the
event loop itself: WAL journaling lets them read the last commit without waiting for a writer,
and under load a hop to a busy worker thread cost them hundreds of milliseconds
(``benchmarks/api_load.py``). Long reads (an event log's replay, recovery) stay on the worker.
"""

import asyncio
import json
import sqlite3
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from orchestrator.frames import JudgedFrame
from schemas.orchestrator import EpisodeEvent, TaskRecord

_SCHEMA = """
CREATE TABLE IF NOT EXISTS tasks (
    id TEXT PRIMARY KEY,
    status TEXT NOT NULL,
    created_at TEXT NOT NULL,
    started_at TEXT,
    ended_at TEXT,
    request TEXT NOT NULL,
    result TEXT,
    error TEXT,
    grounding TEXT,
    client TEXT
);
CREATE INDEX IF NOT EXISTS tasks_status ON tasks (status);
CREATE TABLE IF NOT EXISTS events (
    task_id TEXT NOT NULL REFERENCES tasks (id),
    seq INTEGER NOT NULL,
    kind TEXT NOT NULL,
    sim_time_s REAL,
    wall_time TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (task_id, seq)
);
CREATE TABLE IF NOT EXISTS frames (
    task_id TEXT NOT NULL REFERENCES tasks (id),
    frame INTEGER NOT NULL,
    sim_time_s REAL,
    media_type TEXT NOT NULL,
    image BLOB NOT NULL,
    PRIMARY KEY (task_id, frame)
);
"""

_TASK_FIELDS = (
    "id",
    "status",
    "created_at",
    "started_at",
    "ended_at",
    "request",
    "result",
    "error",
    "grounding",
    "client",
)


def utcnow() -> datetime:
    return datetime.now(UTC)


class TaskStore:
    def __init__(self, path: str) -> None:
        self.path = path
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="orchestrator-sqlite")
        self._conn: sqlite3.Connection | None = None
        self._reader: sqlite3.Connection | None = None  # used on the event loop's thread only

    async def _run(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    # -- lifecycle ---------------------------------------------------------------------------

    async def open(self) -> None:
        await self._run(self._open)

    def _open(self) -> None:
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(self.path, check_same_thread=False)
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._conn.executescript(_SCHEMA)
        columns = {row[1] for row in self._conn.execute("PRAGMA table_info(tasks)")}
        if "grounding" not in columns:  # a store written before tasks kept their grounding
            self._conn.execute("ALTER TABLE tasks ADD COLUMN grounding TEXT")
        if "client" not in columns:  # a database written before tasks were bound to their clients
            self._conn.execute("ALTER TABLE tasks ADD COLUMN client TEXT")
        self._conn.commit()
        if self.path == ":memory:":  # one database per connection: the reader is the writer's
            self._reader = self._conn
        else:
            self._reader = sqlite3.connect(self.path, check_same_thread=False)
            self._reader.execute("PRAGMA query_only=ON")

    async def close(self) -> None:
        if self._reader is not None and self._reader is not self._conn:
            self._reader.close()
        self._reader = None
        if self._conn is not None:
            await self._run(self._conn.close)
            self._conn = None
        self._executor.shutdown(wait=True)

    # -- tasks -------------------------------------------------------------------------------

    async def insert_task(self, record: TaskRecord) -> None:
        row = _task_row(record)
        await self._run(
            self._execute,
            f"INSERT INTO tasks ({', '.join(_TASK_FIELDS)}) VALUES ({', '.join('?' * len(_TASK_FIELDS))})",
            row,
        )

    async def update_task(self, record: TaskRecord) -> None:
        row = _task_row(record)
        await self._run(
            self._execute,
            f"UPDATE tasks SET {', '.join(f'{f} = ?' for f in _TASK_FIELDS[1:])} WHERE id = ?",
            (*row[1:], row[0]),
        )

    async def get_task(self, task_id: str) -> TaskRecord | None:
        rows = self._read(f"SELECT {', '.join(_TASK_FIELDS)} FROM tasks WHERE id = ?", (task_id,))
        return _task_from_row(rows[0]) if rows else None

    async def list_tasks(
        self, status: str | None = None, limit: int = 100, client: str | None = None
    ) -> list[TaskRecord]:
        """The newest tasks, of one status and of one client (None: any)."""
        rows = self._read(
            f"SELECT {', '.join(_TASK_FIELDS)} FROM tasks WHERE (?1 IS NULL OR status = ?1) "
            "AND (?2 IS NULL OR client = ?2) ORDER BY created_at DESC LIMIT ?3",
            (status, client, limit),
        )
        return [_task_from_row(r) for r in rows]

    async def tasks_with_status(self, status: str) -> list[TaskRecord]:
        rows = await self._run(
            self._query, f"SELECT {', '.join(_TASK_FIELDS)} FROM tasks WHERE status = ? ORDER BY created_at", (status,)
        )
        return [_task_from_row(r) for r in rows]

    # -- events ------------------------------------------------------------------------------

    async def append_events(self, events: list[EpisodeEvent]) -> None:
        rows = [(e.task_id, e.seq, e.kind, e.sim_time_s, e.wall_time.isoformat(), json.dumps(e.data)) for e in events]
        await self._run(
            self._executemany,
            "INSERT OR REPLACE INTO events (task_id, seq, kind, sim_time_s, wall_time, data) VALUES (?, ?, ?, ?, ?, ?)",
            rows,
        )

    async def events(self, task_id: str, after_seq: int = -1) -> list[EpisodeEvent]:
        rows = await self._run(
            self._query,
            "SELECT task_id, seq, kind, sim_time_s, wall_time, data FROM events "
            "WHERE task_id = ? AND seq > ? ORDER BY seq",
            (task_id, after_seq),
        )
        return [
            EpisodeEvent(
                task_id=r[0],
                seq=r[1],
                kind=r[2],
                sim_time_s=r[3],
                wall_time=datetime.fromisoformat(r[4]),
                data=json.loads(r[5]),
            )
            for r in rows
        ]

    async def session_ids(self, task_id: str) -> list[str]:
        """The sim sessions the task's episodes opened (its ``session_opened`` events)."""
        rows = await self._run(
            self._query,
            "SELECT data FROM events WHERE task_id = ? AND kind = 'session_opened' ORDER BY seq",
            (task_id,),
        )
        return [sid for (data,) in rows if (sid := json.loads(data).get("session_id"))]

    async def last_seq(self, task_id: str) -> int:
        rows = await self._run(self._query, "SELECT COALESCE(MAX(seq), -1) FROM events WHERE task_id = ?", (task_id,))
        return int(rows[0][0])

    # -- judged frames (orchestrator/frames.py) ----------------------------------------------

    async def append_frames(self, task_id: str, frames: list[JudgedFrame]) -> None:
        rows = [(task_id, f.index, f.sim_time_s, f.media_type, f.image) for f in frames]
        await self._run(
            self._executemany,
            "INSERT OR REPLACE INTO frames (task_id, frame, sim_time_s, media_type, image) VALUES (?, ?, ?, ?, ?)",
            rows,
        )

    async def frame(self, task_id: str, index: int) -> JudgedFrame | None:
        rows = self._read(
            "SELECT frame, sim_time_s, media_type, image FROM frames WHERE task_id = ? AND frame = ?",
            (task_id, index),
        )
        return JudgedFrame(rows[0][0], rows[0][1], rows[0][2], bytes(rows[0][3])) if rows else None

    def _read(self, sql: str, params: tuple) -> list[tuple[Any, ...]]:
        """A point read on the event loop (the read-only connection); see the module's docstring."""
        return self._reader.execute(sql, params).fetchall()

    # -- in the worker thread ----------------------------------------------------------------

    def _execute(self, sql: str, params: tuple) -> None:
        self._conn.execute(sql, params)
        self._conn.commit()

    def _executemany(self, sql: str, rows: list[tuple]) -> None:
        self._conn.executemany(sql, rows)
        self._conn.commit()

    def _query(self, sql: str, params: tuple) -> list[tuple[Any, ...]]:
        return self._conn.execute(sql, params).fetchall()


def _iso(value: datetime | None) -> str | None:
    return value.isoformat() if value else None


def _task_row(record: TaskRecord) -> tuple:
    return (
        record.id,
        record.status,
        _iso(record.created_at),
        _iso(record.started_at),
        _iso(record.ended_at),
        record.request.model_dump_json(),
        record.result.model_dump_json() if record.result else None,
        record.error,
        record.grounding.model_dump_json() if record.grounding else None,
        record.client,
    )


def _task_from_row(row: tuple) -> TaskRecord:
    fields = dict(zip(_TASK_FIELDS, row))
    return TaskRecord.model_validate(
        {
            **fields,
            "request": json.loads(fields["request"]),
            "result": json.loads(fields["result"]) if fields["result"] else None,
            "grounding": json.loads(fields["grounding"]) if fields["grounding"] else None,
        }
    )
