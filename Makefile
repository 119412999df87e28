# Two commands do all set-up on a fresh machine: `make demo` and `make test` (`make venv`: the environment alone).
# `make compat` proves compatibility with the real LeRobot 0.6.1 (Python 3.12 venv, built once).

PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

LEROBOT_VENV := .venv-lerobot
LEROBOT_STAMP := $(LEROBOT_VENV)/.installed
PYTHON312 ?= $(shell pyenv root 2>/dev/null)/versions/3.12.1/bin/python
# `lola-data doctor`'s peers, as their users install them (bench_doctor.py runs their CLIs)
DOCTOR_PEERS_VENV := .venv-doctor-peers
DOCTOR_PEERS_STAMP := $(DOCTOR_PEERS_VENV)/.installed

.PHONY: venv demo test compat bench bench-doctor doctor-peers clean chromium torchcodec

# Stale when pyproject.toml changes: the venv is rebuilt from scratch.
$(STAMP): pyproject.toml
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[test,ray,qwen,view]"
	touch $(STAMP)

$(LEROBOT_STAMP):
	@test -x "$(PYTHON312)" || { echo "make compat needs Python 3.12 (pyenv 3.12.1); set PYTHON312=/path/to/python3.12" >&2; exit 1; }
	rm -rf $(LEROBOT_VENV)
	$(PYTHON312) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install -q "lerobot[dataset]==0.6.1"
	touch $(LEROBOT_STAMP)

# Only the environment (.venv with the project installed editable, the test, ray and qwen extras).
venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/lola-data demo --out build/demo

# the browser the report tests drive through Playwright (never `playwright install`: no downloads)
chromium:
	@test -x /usr/bin/chromium || { apt-get update -q && apt-get install -y -q chromium; }

test: $(STAMP) chromium
	$(PY) -m pytest -q

compat: $(STAMP) $(LEROBOT_STAMP) chromium torchcodec
	LEROBOT_PYTHON=$(abspath $(LEROBOT_VENV))/bin/python $(PY) -m pytest -q tests/compat -o addopts=""

bench: $(STAMP) $(LEROBOT_STAMP) torchcodec
	LEROBOT_PYTHON=$(abspath $(LEROBOT_VENV))/bin/python $(PY) benchmarks/bench_writer.py
	LEROBOT_PYTHON=$(abspath $(LEROBOT_VENV))/bin/python $(PY) benchmarks/bench_stream.py
	$(PY) benchmarks/render_docs.py

bench-doctor: $(STAMP) $(DOCTOR_PEERS_STAMP)
	$(PY) benchmarks/bench_doctor.py

clean:
	rm -rf $(VENV) $(LEROBOT_VENV) $(DOCTOR_PEERS_VENV) build
