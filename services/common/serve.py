"""Run a service: ``python -m services.common.serve services.planner.main:app_factory``.

The app factory reads its settings from the environment (host and port included). Settings it
cannot start with end the process with code 2 and, after the traceback, one line on stderr::

    planner cannot start: PLANNER_BACKEND='bogus' is not a planner backend; valid: hf, openai, symbolic

which ``doremi up`` shows as the reason (the traceback stays in the service's log). The service
then logs JSON lines (``services/common/logs.py``) at its ``*_LOG_LEVEL``.
"""

import importlib
import sys
import traceback

import uvicorn

from services.common.logs import configure_logging
from services.common.settings import SettingsError

CANNOT_START = " cannot start: "
"""What the last line of a service that could not start says, after the service's name."""


def main(argv: list[str]) -> int:
    if len(argv) != 1 or ":" not in argv[0]:
        print("usage: python -m services.common.serve MODULE:APP_FACTORY", file=sys.stderr)
        return 2
    module_name, _, attr = argv[0].partition(":")
    service = module_name.split(".")[-2] if module_name.count(".") else module_name
    try:
        app = getattr(importlib.import_module(module_name), attr)()
    except SettingsError as exc:
        traceback.print_exc()
        print(f"{service}{CANNOT_START}{exc}", file=sys.stderr, flush=True)
        return 2
    except Exception as exc:
        traceback.print_exc()
        print(f"{service}{CANNOT_START}{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        return 2
    settings = app.state.settings
    configure_logging(app.state.service_name, settings.log_level)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_config=None,
        log_level=settings.log_level,
        access_log=False,
        timeout_graceful_shutdown=5,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
