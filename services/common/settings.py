"""Settings shared by every service; each service subclasses with its env prefix and port."""

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class ServiceSettings(BaseSettings):
    """Common knobs. Subclasses set ``env_prefix`` (``PLANNER_``, ``DETECTOR_``, ``SIM_``, ``ORCH_``)."""

    model_config = SettingsConfigDict(extra="forbid", validate_default=True)

    host: str = Field(default="127.0.0.1", description="Bind address.")
    port: int = Field(default=8100, ge=1, le=65535)
    max_body_bytes: int = Field(default=1_048_576, ge=1024, description="Larger request bodies get a 413 problem.")
    threads: int = Field(default=1, ge=1, le=256, description="torch/BLAS/OpenMP/llvmpipe threads of this process.")
    log_level: str = Field(default="info", pattern="^(critical|error|warning|info|debug|trace)$")
