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

.PHONY: install studio serve test check format bench clean lerobot-check

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -c "import torch" 2>/dev/null || $(PIP) install -q "$(TORCH_SPEC)"
	$(PIP) install -q -e ".[dev,export,ros2,ray]"
	touch $(STAMP)

install: $(STAMP)

studio: install
	$(VENV)/bin/dexforce studio

serve: install
	$(VENV)/bin/dexforce serve

test: install
	$(PY) -m pytest -q

check: install
	$(VENV)/bin/ruff format --check dexforce_core server studio_ui tests benchmarks tools
	$(VENV)/bin/ruff check dexforce_core server studio_ui tests benchmarks tools
	$(VENV)/bin/mypy dexforce_core server studio_ui

format: install
	$(VENV)/bin/ruff format dexforce_core server studio_ui tests benchmarks tools
	$(VENV)/bin/ruff check --fix dexforce_core server studio_ui tests benchmarks tools

# The quick benchmarks; `dexforce bench tasks` and benchmarks/bench_policies.py take longer.
bench: install
	$(VENV)/bin/dexforce bench sim
	$(VENV)/bin/dexforce bench recording
	$(VENV)/bin/dexforce bench learn
	$(PY) benchmarks/bench_server.py
	$(PY) benchmarks/bench_ui.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache

# LeRobot itself loads an export (outside CI): lerobot 0.6.1 needs Python >= 3.12 and
# torch < 2.12, which conflict with the project's pins, so it gets a venv of its own,
# outside the repository. On x86_64 PyPI serves CUDA builds of torch (several GB).
LEROBOT_PYTHON ?= $(HOME)/.pyenv/versions/3.12.1/bin/python
LEROBOT_ENV    ?= $(abspath ../envs/lerobot)
LEROBOT_TORCH  ?= torch==2.9.1 torchvision==0.24.1
LEROBOT_OUT    ?= $(abspath ../envs/lerobot-check)

$(LEROBOT_ENV)/.installed:
	$(LEROBOT_PYTHON) -m venv $(LEROBOT_ENV)
	$(LEROBOT_ENV)/bin/pip install -q "lerobot[dataset]==0.6.1" $(LEROBOT_TORCH)
	touch $@

lerobot-check: install $(LEROBOT_ENV)/.installed
	rm -rf $(LEROBOT_OUT)
	$(PY) tools/lerobot_check/make_export.py $(LEROBOT_OUT)
	HF_HUB_OFFLINE=1 $(LEROBOT_ENV)/bin/python tools/lerobot_check/check.py $(LEROBOT_OUT)
