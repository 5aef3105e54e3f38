# DexForce Studio. A newcomer needs two commands: `make studio` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
# torch: a plain `torch` requirement may resolve to a multi-GB CUDA build; pin the
# CPU wheel this project is tested with unless the user already has torch.
TORCH_SPEC ?= torch==2.13.0
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl
# Offline copy of Menagerie's Allegro beside the clone (as in CI); otherwise the
# mujoco-menagerie package downloads and caches it on first use.
MENAGERIE_ROOT ?= $(abspath $(wildcard ../shared/menagerie))
ifneq ($(MENAGERIE_ROOT),)
export MENAGERIE_ROOT
endif

.PHONY: install studio serve test check format bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -c "import torch" 2>/dev/null || $(PIP) install -q "$(TORCH_SPEC)"
	$(PIP) install -q -e ".[dev,ros2]"
	touch $(STAMP)

install: $(STAMP)

studio: install
	$(VENV)/bin/dexforce studio

serve: install
	$(VENV)/bin/dexforce serve

test: install
	$(PY) -m pytest -q

check: install
	$(VENV)/bin/ruff format --check dexforce_core server studio_ui tests benchmarks
	$(VENV)/bin/ruff check dexforce_core server studio_ui tests benchmarks
	$(VENV)/bin/mypy dexforce_core server studio_ui

format: install
	$(VENV)/bin/ruff format dexforce_core server studio_ui tests benchmarks
	$(VENV)/bin/ruff check --fix dexforce_core server studio_ui tests benchmarks

# The quick benchmarks; `dexforce bench tasks` and benchmarks/bench_policies.py take longer.
bench: install
	$(VENV)/bin/dexforce bench sim
	$(VENV)/bin/dexforce bench recording
	$(VENV)/bin/dexforce bench learn
	$(PY) benchmarks/bench_server.py
	$(PY) benchmarks/bench_ui.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
