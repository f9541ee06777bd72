"""Planner settings (env prefix ``PLANNER_``)."""

from functools import lru_cache

from pydantic import Field, field_validator
from pydantic_settings import SettingsConfigDict

from services.common.settings import ServiceSettings
from services.planner.backends import REGISTRY


class PlannerSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="PLANNER_", extra="forbid", validate_default=True)

    port: int = Field(default=8101, ge=1, le=65535)
    backend: str = Field(default="symbolic", description="Planner backend: " + ", ".join(REGISTRY.names()))

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, name: str) -> str:
        return REGISTRY.check(name)


@lru_cache
def get_settings() -> PlannerSettings:
    return PlannerSettings()
