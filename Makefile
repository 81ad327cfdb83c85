# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
# Each creates .venv and installs the project into it when pyproject.toml changed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo drive test lint format bench mjcf clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,ray]'
	touch $(STAMP)

# The main job: the paper's comparison as a headless batch (re-running resumes it).
demo: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/ssmr batch paper --out out/batch-paper --resume
	@cat out/batch-paper/results.md

# Open-loop drive over ISO 8608 class C ground, with a summary of loads and travel.
drive: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/ssmr demo

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: $(STAMP)
	$(PY) bench/physics.py

mjcf: $(STAMP)
	$(VENV)/bin/ssmr mjcf --out mjcf

clean:
	rm -rf $(VENV) build dist *.egg-info
