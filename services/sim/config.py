"""Sim settings (env prefix ``SIM_``)."""

from functools import lru_cache

from pydantic import Field, model_validator
from pydantic_settings import SettingsConfigDict

from services.common.settings import ServiceSettings


class SimSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="SIM_", extra="forbid", validate_default=True)

    port: int = Field(default=8103, ge=1, le=65535)
    max_sessions: int = Field(default=16, ge=1, le=1024, description="Open sessions at once; more get a 429 problem.")
    session_idle_ttl_s: float = Field(
        default=900.0, gt=0.0, description="A session untouched this long is closed when a new one is opened."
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
