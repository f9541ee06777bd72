"""An orchestrator process with the real planner, detector and sim in it (``open_stack``'s
in-process apps), for the browser tests and the dashboard benchmark:
``python -m tests.browser.serve_dashboard PORT DB_PATH``."""

import asyncio
import os
import sys

os.environ.setdefault("MUJOCO_GL", "osmesa")

import uvicorn  # noqa: E402

from orchestrator.config import OrchestratorSettings  # noqa: E402
from orchestrator.main import create_app  # noqa: E402
from orchestrator.stack import open_stack  # noqa: E402


async def serve(port: int, db_path: str) -> None:
    settings = OrchestratorSettings(db_path=db_path, port=port, max_concurrent_episodes=8)
    async with open_stack(settings) as services:
        app = create_app(settings, services=lambda request: services)
        await uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")).serve()


if __name__ == "__main__":
    asyncio.run(serve(int(sys.argv[1]), sys.argv[2]))
