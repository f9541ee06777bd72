"""Settings shared by every service; each service subclasses with its env prefix and port."""

import re
from typing import Any, Self

from pydantic import Field, SecretStr, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict


class SettingsError(ValueError):
    """Settings from the environment that a service cannot start with; its message is one line
    per bad variable, naming the variable, the value given and what is valid."""


class ServiceSettings(BaseSettings):
    """Common knobs. Subclasses set ``env_prefix`` (``PLANNER_``, ``DETECTOR_``, ``SIM_``, ``ORCH_``)."""

    model_config = SettingsConfigDict(extra="forbid", validate_default=True)

    host: str = Field(default="127.0.0.1", description="Bind address.")
    port: int = Field(default=8100, ge=1, le=65535)
    max_body_bytes: int = Field(default=1_048_576, ge=1024, description="Larger request bodies get a 413 problem.")
    threads: int = Field(default=1, ge=1, le=256, description="torch/BLAS/OpenMP/llvmpipe threads of this process.")
    tokens: SecretStr | None = Field(
        default=None,
        description="Clients the /v1 routes accept: 'client:token' entries separated by commas or newlines (a token "
        "of 16 characters or more); unset, with no tokens_file: no token is asked for.",
    )
    tokens_file: str | None = Field(default=None, description="A secret file of 'client:token' entries, one a line.")
    trusted_hosts: str = Field(
        default="*",
        description="Host header values served, comma-separated ('*.example.org' matches subdomains; '*': any); "
        "a request for another host gets a 400.",
    )
    log_level: str = Field(
        default="info",
        pattern="^(critical|error|warning|info|debug|trace)$",
        description="Level of the service's log (JSON lines on stderr); 'info' includes one line per request.",
    )

    @classmethod
    def from_env(cls) -> Self:
        """The settings of the environment, or :class:`SettingsError` naming each bad variable."""
        try:
            return cls()
        except ValidationError as exc:
            prefix = cls.model_config.get("env_prefix", "")
            raise SettingsError("; ".join(env_error_lines(exc, prefix, list(cls.model_fields)))) from exc


def env_error_lines(exc: ValidationError, prefix: str, fields: list[str]) -> list[str]:
    """``PLANNER_BACKEND='bogus' is not a planner backend; valid: hf, openai, symbolic``,
    ``DETECTOR_VIOLATION_CONFIDENCE=1.5: must be less than 1``: one line per error; a check
    across fields names the variables of the fields it mentions."""
    lines = []
    for error in exc.errors(include_url=False):
        reason = str(error.get("msg", "invalid")).removeprefix("Value error, ")
        reason = reason.replace("Input should be", "must be")
        loc = [str(part) for part in error.get("loc", ())]
        if not loc:
            lines.append(re.sub(r"\b(" + "|".join(fields) + r")\b", lambda m: prefix + m[1].upper(), reason))
            continue
        variable = f"{prefix}{loc[0].upper()}"
        value = _shown(error.get("input"))
        if reason.startswith(value):
            lines.append(f"{variable}={reason}")
        else:
            lines.append(f"{variable}={value}: {reason}")
    return lines


def _shown(value: Any) -> str:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return repr(value)
        return value
    return repr(value)
