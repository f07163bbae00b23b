# her_lab: every target creates what it needs (.venv) on a fresh machine, from
# constraints.txt: the versions the project is tested with (environment.md).
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
EXTRAS  := test,lab,bench,sweep
# torch first, on its own: on this project's machines pip's index gives the CPU build; on
# another Linux machine pip would download a CUDA build of several GB, which
# `make TORCH_INDEX=https://download.pytorch.org/whl/cpu ...` avoids (environment.md).
TORCH   := torch==2.13.0
TORCH_INDEX ?=
export MUJOCO_GL ?= egl

.PHONY: venv demo test test-fast test-latest lock lint lab view bench clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) $(TORCH)
	$(BIN)/pip install -q -c constraints.txt -e ".[$(EXTRAS)]"
	touch $(STAMP)

venv: $(STAMP)

## make demo: train DDPG on Pendulum-v1 (progress bar), evaluate it, write runs/demo-pendulum/
demo: $(STAMP)
	$(BIN)/her-lab train Pendulum-v1 --run-dir runs/demo-pendulum --force
	$(BIN)/her-lab eval runs/demo-pendulum/checkpoint.pt --episodes 10
	@echo "learning curve: runs/demo-pendulum/learning_curve.png"
	$(BIN)/her-lab eval assets/checkpoints/FetchPickAndPlace-v4.pt --episodes 10

## make test: lint, unit + integration tests, notebooks (nbval)
test: $(STAMP)
	$(BIN)/ruff check her_lab tests benchmarks
	$(BIN)/pytest -q

## make test-fast: lint and the tests that train nothing and start no browser or notebook
test-fast: $(STAMP)
	$(BIN)/ruff check her_lab tests benchmarks
	$(BIN)/pytest -q -m "not slow and not browser"

## make test-latest: the tests against the newest releases of every dependency (.venv-latest)
test-latest:
	rm -rf .venv-latest
	$(PY) -m venv .venv-latest
	.venv-latest/bin/pip install -q --upgrade pip
	.venv-latest/bin/pip install -q $(TORCH)
	.venv-latest/bin/pip install -q -e ".[$(EXTRAS)]"
	.venv-latest/bin/pip freeze --exclude-editable | diff constraints.txt - || true
	.venv-latest/bin/pytest -q

## make lock: rewrite constraints.txt from a fresh resolve of pyproject.toml (then run make test)
lock:
	rm -rf .venv-lock
	$(PY) -m venv .venv-lock
	.venv-lock/bin/pip install -q --upgrade pip
	.venv-lock/bin/pip install -q $(TORCH)
	.venv-lock/bin/pip install -q -e ".[$(EXTRAS)]"
	( echo "# The versions her_lab is tested with: make lock writes this file (environment.md)."; \
	  .venv-lock/bin/pip freeze --exclude-editable | grep -v -i -E '^(torch|nvidia-|triton)' ) > constraints.txt
	rm -rf .venv-lock

lint: $(STAMP)
	$(BIN)/ruff check her_lab tests benchmarks

## make lab: JupyterLab on notebooks/ (LAB_ARGS="--port=8890" to pass it options)
lab: $(STAMP)
	# --allow-root: JupyterLab refuses root (containers, CI) without it; for anyone else it does nothing.
	$(BIN)/jupyter lab --no-browser --allow-root --notebook-dir=notebooks $(LAB_ARGS)

## make bench: env steps/s and updates/s against the machine's floors (benchmarks/RESULTS.md, Performance)
bench: $(STAMP)
	$(BIN)/python -m benchmarks.throughput --out benchmarks/results/throughput.json

## make view: the shipped FetchPickAndPlace agent in the 3D viewer
view: $(STAMP)
	$(BIN)/her-lab view assets/checkpoints/FetchPickAndPlace-v4.pt --episodes 5

clean:
	rm -rf $(VENV) .venv-latest .venv-lock runs .pytest_cache
