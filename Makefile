# The two set-up commands of the README: `make demo` (a real episode on the embedded defaults)
# and `make test` (the test suite). Both create .venv/ first, idempotently.
.PHONY: venv demo test up down bench clean

VENV := .venv
PY := $(VENV)/bin/python

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	scripts/setup.sh
	touch $@

demo: venv
	MUJOCO_GL=osmesa $(VENV)/bin/doremi demo

test: venv
	MUJOCO_GL=osmesa $(PY) -m pytest -q

up: venv
	MUJOCO_GL=osmesa $(VENV)/bin/doremi up

down:
	$(VENV)/bin/doremi down

clean:
	rm -rf $(VENV) .doremi .pytest_cache
