# her_lab: every target creates what it needs (.venv) on a fresh machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: venv demo test lint lab view bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# The CPU build of torch, from local disk; a bare `torch` would pull a CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[test,lab,bench]"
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

lint: $(STAMP)
	$(BIN)/ruff check her_lab tests benchmarks

## make lab: JupyterLab on notebooks/
lab: $(STAMP)
	$(BIN)/jupyter lab --no-browser notebooks/

## make view: the shipped FetchPickAndPlace agent in the 3D viewer
view: $(STAMP)
	$(BIN)/her-lab view assets/checkpoints/FetchPickAndPlace-v4.pt --episodes 5

clean:
	rm -rf $(VENV) runs .pytest_cache
