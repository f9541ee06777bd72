"""The one base model of the wire contract."""

from pydantic import BaseModel, ConfigDict, Field


class WireModel(BaseModel):
    """Every request and response body derives from this.

    ``extra="forbid"``: a misspelt field is an error (422 problem naming it), never silently
    ignored, so a client learns at once that its request did not mean what it thought.
    """

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class ModelWork(WireModel):
    """Fields that every response that did model work carries (docs/design.md "Wire contract")."""

    backend: str = Field(description="Registry name of the backend that answered, e.g. 'hf'.")
    model: str = Field(description="Model id or path the backend loaded, e.g. 'SmolLM2-135M-Instruct'.")
    latency_ms: float = Field(ge=0, description="Wall time of the model work, in milliseconds.")
