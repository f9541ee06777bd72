"""An orchestrator process over the fake services, for the restart test: ``python -m
tests.orchestrator.serve_with_fakes PORT DB_PATH``."""

import sys

import uvicorn

from orchestrator.config import OrchestratorSettings
from orchestrator.main import create_app
from tests.orchestrator.conftest import FakeStack


def main() -> None:
    port, db_path = int(sys.argv[1]), sys.argv[2]
    stack = FakeStack()
    app = create_app(OrchestratorSettings(db_path=db_path, port=port), services=lambda request: stack.services())
    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning")


if __name__ == "__main__":
    main()
