# floejam: `make demo` sets everything up in a virtual environment and runs the default scenario;
# `make test` does the same setup and runs the whole test suite.
PYTHON ?= python3
VENV ?= .venv
PYTEST_ARGS ?=

.PHONY: setup demo test test-fast test-docker verify clean help

help:
	@echo "make demo       setup, then floejam run scenarios/default.toml --design two_piers --out runs/demo"
	@echo "make setup      create $(VENV) and install all four components (editable)"
	@echo "make test       setup, then run every test"
	@echo "make test-fast  setup, then run the tests not marked slow"
	@echo "make test-docker  build the images and run the default scenario with docker-compose (root)"
	@echo "make verify     setup, then floejam verify --report docs/verification.md"

setup:
	PYTHON=$(PYTHON) scripts/install.sh --venv $(VENV) --editable --test all

# A run never writes over another: when runs/demo exists the demo goes to a new folder named
# after the time, and says so.
demo: setup
	@out=runs/demo; \
	if [ -e "$$out" ]; then \
	  out="runs/demo-$$(date -u +%Y%m%dT%H%M%SZ)"; \
	  echo "make demo: runs/demo exists (kept as it is); this run goes to $$out"; \
	fi; \
	$(VENV)/bin/floejam run scenarios/default.toml --design two_piers --out "$$out" || exit $$?; \
	echo "make demo: the results are in $$out: summary.json (per design: peak and mean pier force, moment, ice passed, jammed or not), DESIGN/pier_loads.csv, DESIGN/pier_series.csv, DESIGN/sections.csv, manifest.json; see docs/orchestrator.md"

test: setup
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

test-fast: setup
	$(VENV)/bin/python -m pytest -m "not slow" $(PYTEST_ARGS)

test-docker:
	scripts/test_docker.sh

verify: setup
	$(VENV)/bin/floejam verify --report docs/verification.md

clean:
	rm -rf $(VENV) dem_cpp/build
