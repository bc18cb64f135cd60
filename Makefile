# Every target sets up .venv first when needed (see scripts/dev.py, usable without make).
PYTHON ?= python3
DEV := $(PYTHON) scripts/dev.py

.PHONY: setup run test bench lint
setup:
	$(DEV) setup
run:
	$(DEV) run
test:
	$(DEV) test $(PYTEST_ARGS)
bench:
	$(DEV) bench
lint:
	$(DEV) lint
