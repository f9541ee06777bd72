"""Backend registry: name → lazy factory, so heavy imports happen only in the backend chosen."""

import importlib
from collections.abc import Callable, Iterable
from typing import Any


class UnknownBackendError(ValueError):
    pass


class BackendRegistry:
    """Maps a backend name to ``"module:attr"``, imported only when the backend is built.

    An unknown name fails with the list of valid names (like transformers' PipelineRegistry).
    """

    def __init__(self, service: str, entries: dict[str, str]) -> None:
        self.service = service
        self._entries = dict(entries)

    def names(self) -> list[str]:
        return sorted(self._entries)

    def register(self, name: str, target: str) -> None:
        """Add a backend (plugins, test fakes): ``target`` is ``"module:attr"``."""
        self._entries[name] = target

    def check(self, name: str) -> str:
        if name not in self._entries:
            raise UnknownBackendError(f"{name!r} is not a {self.service} backend; valid: {', '.join(self.names())}")
        return name

    def resolve(self, name: str) -> Callable[..., Any]:
        module_name, _, attr = self._entries[self.check(name)].partition(":")
        return getattr(importlib.import_module(module_name), attr)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterable[str]:
        return iter(self.names())
