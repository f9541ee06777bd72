"""The sim's request errors: a leaf module, so scenes, tasks and the API share them without a cycle."""


class SceneError(ValueError):
    """A request that names something the scene does not have; becomes a 422 problem naming ``field``."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason
