# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
# Each creates .venv and installs into it, from the exact versions of requirements.lock, when
# the lock or pyproject.toml changed. `make lock` refreshes the lock from pyproject's ranges.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
LOCK := requirements.lock
# Every extra the tests use: the lock holds all of them, so a fresh clone tests what CI tests.
LOCK_EXTRAS := test,ray,video,live,gym
LOCK_VENV := .venv-lock

.PHONY: demo drive test lint format bench mjcf docs lock clean

# The lock pins pip and setuptools too; the project itself installs without resolving anything
# (--no-deps) and builds with the locked setuptools (--no-build-isolation). Its bytecode is
# compiled here: with PYTHONDONTWRITEBYTECODE set (as on these machines) every process would
# otherwise compile ~160 modules again, 0.2-0.35 s of each `ssmr` start (docs/performance.md).
# The compiled kernels (setup.py) are built by the editable install: a changed C source
# rebuilds them. `make` builds them only if a C compiler is found; else the Python loops run.
NATIVE_SOURCES := $(wildcard ssmr_mj/*/*.c controllers/*.c)
$(STAMP): pyproject.toml setup.py $(LOCK) $(NATIVE_SOURCES)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --require-virtualenv -r $(LOCK)
	$(PY) -m pip install --quiet --require-virtualenv --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	$(PY) -m compileall -q ssmr_mj controllers mjcf scenarios
	touch $(STAMP)

# Refresh on purpose (and say why in the commit): resolves pyproject.toml's ranges in a
# throw-away venv and writes every installed version, pip and setuptools included. The current
# lock is kept as constraints, so adding a dependency pins only what it brings; `make lock
# UPGRADE=1` drops them and takes today's releases of everything.
LOCK_CONSTRAINTS := $(if $(UPGRADE),,$(if $(wildcard $(LOCK)),-c $(LOCK),))
lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade $(LOCK_CONSTRAINTS) pip setuptools
	$(LOCK_VENV)/bin/python -m pip install --quiet $(LOCK_CONSTRAINTS) '.[$(LOCK_EXTRAS)]'
	{ echo "# Exact versions that make demo/test install. Made by 'make lock' on"; \
	  echo "# $$($(LOCK_VENV)/bin/python -c 'import platform as p; print(p.python_implementation(), p.python_version(), p.system(), p.machine())')"; \
	  echo "# from pyproject.toml with extras [$(LOCK_EXTRAS)]. Do not edit by hand."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --all --exclude ssmr-mj; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf $(LOCK_VENV)

# The main job: the paper's comparison as a headless batch (re-running resumes it).
# After a code change the batch refuses to resume runs of the old code (docs/batches.md):
# `make demo FORCE=1` reruns them all.
demo: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/ssmr batch paper --out out/batch-paper --resume $(if $(FORCE),--force,)
	@cat out/batch-paper/results.md

# Open-loop drive over ISO 8608 class C ground, with a summary of loads and travel.
drive: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/ssmr demo

# The suite is sized for 2 cores: two pytest-xdist workers, each taking whole test files (a
# file's module fixtures are built once, and its tests' order is kept). TEST_WORKERS=0 runs it
# in this one process.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# Every ratio of docs/performance.md beside its target (bench/all.py lists the scripts).
bench: $(STAMP)
	$(PY) bench/all.py

mjcf: $(STAMP)
	$(VENV)/bin/ssmr mjcf --out mjcf

# Rewrite the generated tables in mjcf/README.md, docs/scenarios.md, docs/model.md (a test checks them).
docs: $(STAMP)
	$(PY) -m ssmr_mj.docs_tables

clean:
	rm -rf $(VENV) $(LOCK_VENV) build dist *.egg-info
	rm -f ssmr_mj/*/*.so controllers/*.so
