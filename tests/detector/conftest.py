"""Detector tests: offscreen MuJoCo, one thread, no hub (the root conftest sets the rest)."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")


@pytest.fixture(scope="session")
def encoder():
    """The MiniLM question encoder, loaded once for every compact-detector test."""
    from services.detector.compact.text import QuestionEncoder

    return QuestionEncoder()
