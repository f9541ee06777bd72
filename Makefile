# The two set-up commands of the README: `make demo` (a real episode on the embedded defaults)
# and `make test` (the test suite). Both create .venv/ first, idempotently.
.PHONY: venv demo test up down bench clean

VENV := .venv
PY := $(VENV)/bin/python

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	scripts/setup.sh
	touch $@

# One DoReMi stacking episode with a drop mid-transport, detected and recovered (README).
demo: venv
	MUJOCO_GL=osmesa $(VENV)/bin/doremi run --task stack_in_order \
		--instruction "Stack blocks in the order of blue, red, and green" \
		--policy doremi --seed 18 --drop-p 0.3

test: venv
	MUJOCO_GL=osmesa $(PY) -m pytest -q

up: venv
	MUJOCO_GL=osmesa $(VENV)/bin/doremi up

down:
	$(VENV)/bin/doremi down

clean:
	rm -rf $(VENV) .doremi .pytest_cache
