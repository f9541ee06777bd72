"""Sim settings (env prefix ``SIM_``)."""

from functools import lru_cache

from pydantic import Field, model_validator
from pydantic_settings import SettingsConfigDict

from schemas.sim import MAX_VIEWS
from services.common.settings import ServiceSettings


class SimSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="SIM_", extra="forbid", validate_default=True)

    port: int = Field(default=8103, ge=1, le=65535)
    max_sessions: int = Field(default=16, ge=1, le=1024, description="Open sessions at once; more get a 429 problem.")
    session_lease_s: float = Field(
        default=60.0,
        gt=0.0,
        description="A session no request has touched this long is closed (its owner stopped stepping it, e.g. "
        "a crashed orchestrator); every request naming the session renews its lease. Longer than any call's "
        "timeout of the orchestrator (planner 30 s), so a live episode that waits on its planner keeps it.",
    )
    max_renderers: int = Field(
        default=16,
        ge=MAX_VIEWS,
        le=256,
        description="Offscreen renderers cached across all sessions (one per session, frame size and view; "
        "tens of MB each); the least recently used is closed beyond this.",
    )
    physics_dt_s: float = Field(default=0.002, gt=0.0, le=0.01, description="MuJoCo timestep.")
    control_dt_s: float = Field(default=0.01, gt=0.0, le=0.1, description="Skill and disturbance tick.")
    frame_width: int = Field(default=224, ge=16, le=1024, description="Default frame width.")
    frame_height: int = Field(default=224, ge=16, le=1024, description="Default frame height.")

    @model_validator(mode="after")
    def _control_is_multiple_of_physics(self) -> "SimSettings":
        ratio = self.control_dt_s / self.physics_dt_s
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"control_dt_s={self.control_dt_s} must be a whole multiple of physics_dt_s={self.physics_dt_s}"
            )
        return self


@lru_cache
def get_settings() -> SimSettings:
    return SimSettings.from_env()
