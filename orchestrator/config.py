"""Orchestrator settings (env prefix ``ORCH_``)."""

from functools import lru_cache

from pydantic import Field, SecretStr, model_validator
from pydantic_settings import SettingsConfigDict

from services.common.auth import is_loopback, parse_entries, read_secret
from services.common.settings import ServiceSettings, SettingsError


class OrchestratorSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="ORCH_", extra="forbid", validate_default=True)

    port: int = Field(default=8100, ge=1, le=65535)
    planner_url: str = Field(
        default="http://127.0.0.1:8101",
        description="Base URL of the planner service, or several comma-separated: replicas, requests spread over "
        "the healthy ones.",
    )
    detector_url: str = Field(
        default="http://127.0.0.1:8102",
        description="Base URL of the detector service, or several comma-separated: replicas, requests spread over "
        "the healthy ones.",
    )
    sim_url: str = Field(default="http://127.0.0.1:8103", description="Base URL of the sim service.")
    db_path: str = Field(
        default=".doremi/orchestrator.sqlite3",
        description="SQLite file of tasks, results and events (':memory:' for none).",
    )
    max_concurrent_episodes: int = Field(
        default=2, ge=1, le=256, description="Episodes that run at once; the rest wait in a queue."
    )
    max_queued_tasks: int = Field(default=1000, ge=1, description="Submissions beyond this get a 429 problem.")

    # Each scene's episode limit is the sim's (SessionInfo.time_limit_s); these only override it.
    time_limit_tabletop_s: float | None = Field(
        default=None, gt=0, description="Overrides the sim's episode limit of the tabletop tasks (none: the sim's)."
    )
    time_limit_room_s: float | None = Field(
        default=None, gt=0, description="Overrides the sim's episode limit of the room tasks (none: the sim's)."
    )
    episode_wall_margin_s: float = Field(
        default=5.0,
        gt=0,
        le=600,
        description="Wall seconds an episode may take beyond its time limit (in wall time: over the realtime "
        "rate; the fast clock is held to rate 1) before it ends failed, naming the service it waited on.",
    )
    max_steps: int = Field(
        default=64, ge=1, le=10_000, description="Steps one episode may run; more end it (step_limit)."
    )
    sim_step_s: float = Field(
        default=0.05, gt=0, le=1.0, description="Sim time advanced by one step call while a skill runs."
    )
    realtime_rate: float = Field(
        default=1.0, gt=0, le=100.0, description="Sim seconds per wall second in the realtime clock."
    )
    frame_camera: str = Field(
        default="auto",
        description="Camera the detector looks through, or several joined by '+'; 'auto': the one the detector's "
        "model names (its /readyz 'camera'), else 'front'. A camera the scene lacks falls back to its first.",
    )
    frame_size: int = Field(default=224, ge=16, le=1024)
    frames_kept: int = Field(
        default=256,
        ge=0,
        le=10_000,
        description="Frames the detector judged kept per episode for the dashboard (its last ones; stored with the "
        "task when it ends); 0: none.",
    )
    video_dir: str = Field(default=".doremi/videos", description="Where episode videos of tasks with record_video go.")
    video_max_files: int = Field(
        default=200, ge=1, description="Films kept in video_dir; after each one is written the oldest go beyond this."
    )
    video_max_mb: float = Field(
        default=1024.0, gt=0, description="Megabytes of films kept in video_dir; the oldest go beyond this."
    )

    planner_timeout_s: float | None = Field(
        default=None,
        gt=0,
        description="Seconds one plan may take; unset: the planner's own (its /readyz plan_timeout_s: 10 s symbolic, "
        "600 s hf on a CPU, 120 s hf on a GPU, PLANNER_OPENAI_TIMEOUT_S + 5 s openai). A timeout is not retried.",
    )
    detector_timeout_s: float = Field(default=5.0, gt=0, description="Seconds one detection may take.")
    sim_timeout_s: float = Field(default=10.0, gt=0, description="Seconds one sim call may take.")
    retries: int = Field(
        default=3,
        ge=0,
        le=10,
        description="Retries after a refused connection, or of a safe call after a dropped connection or a 503; "
        "never after a timeout or another error answer.",
    )
    backoff_base_s: float = Field(default=0.05, ge=0, description="First retry delay; doubles each retry.")
    backoff_max_s: float = Field(default=1.0, ge=0, description="Cap of one retry delay.")
    replica_cooldown_s: float = Field(
        default=2.0,
        gt=0,
        le=600,
        description="A replica whose connection failed is skipped this long, then tried again.",
    )
    max_consecutive_missed_ticks: int = Field(
        default=5,
        ge=1,
        le=1000,
        description="Detector ticks in a row without an answer after which the episode fails (fault policy).",
    )

    service_token: SecretStr | None = Field(
        default=None,
        description="This orchestrator's 'client:token' entry in the planner's, detector's and sim's tokens lists; "
        "its token goes with every call to them. Unset: calls carry none.",
    )
    service_token_file: str | None = Field(default=None, description="A secret file holding service_token.")
    max_missed_tick_share: float = Field(
        default=0.1,
        ge=0.0,
        le=1.0,
        description="An episode whose missed detector ticks pass this share of its ticks ends failed ('monitored "
        "blind'), mid-way once 20 ticks are counted, else when it ends; 1: never.",
    )
    realtime_capacity: int | None = Field(
        default=None,
        ge=1,
        le=10_000,
        description="Realtime episodes with a detector run at once at most (the rest stay queued); unset: measured "
        "from the detector's /readyz frames_per_s × its replicas × Δt × detector_utilisation.",
    )
    detector_utilisation: float = Field(
        default=0.5,
        gt=0.0,
        le=1.0,
        description="Share of the detector's measured forward throughput the realtime capacity may use (the rest: "
        "HTTP, frame decoding, jitter).",
    )

    @model_validator(mode="after")
    def _backoff_consistent(self) -> "OrchestratorSettings":
        if self.backoff_max_s < self.backoff_base_s:
            raise ValueError("backoff_max_s must be >= backoff_base_s")
        return self

    @model_validator(mode="after")
    def _token_beyond_loopback(self) -> "OrchestratorSettings":
        # the task API holds every task's request, result, frames and films: off this machine only with a token
        if not is_loopback(self.host) and self.tokens is None and self.tokens_file is None:
            raise ValueError(
                f"host {self.host!r} listens beyond loopback: set tokens or tokens_file (its clients' bearer secrets)"
            )
        return self

    def service_bearer(self) -> str | None:
        """The token of ``service_token`` (or ``service_token_file``) sent to the services, or None."""
        inline = self.service_token.get_secret_value() if self.service_token is not None else None
        text = read_secret(inline, self.service_token_file, "ORCH_SERVICE_TOKEN")
        if text is None:
            return None
        entries = parse_entries(text, "ORCH_SERVICE_TOKEN")
        if len(entries) != 1:
            raise SettingsError(f"ORCH_SERVICE_TOKEN: holds {len(entries)} 'client:token' entries; give one")
        return next(iter(entries.values()))

    def time_limit_for(self, scene: str) -> float | None:
        """The override of ``scene``'s episode limit, or None to take the sim's (SessionInfo.time_limit_s)."""
        return self.time_limit_room_s if scene == "room" else self.time_limit_tabletop_s


@lru_cache
def get_settings() -> OrchestratorSettings:
    return OrchestratorSettings.from_env()
