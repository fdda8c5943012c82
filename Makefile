# so3loco: `make demo` and `make test` do all the set-up on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: demo test install install-test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip setuptools wheel

install: $(BIN)/python
	$(BIN)/python -m pip install -q -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[test,train]"

demo: install
	$(BIN)/so3loco paper-fig3 --out results/fig3

test: install-test lint
	$(BIN)/python -m pytest -q

lint: install-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: install
	OMP_NUM_THREADS=1 taskset -c 0 $(BIN)/so3loco bench nmpc --json results/bench_nmpc.json

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache

# The README's result tables, one command each (long: minutes to an hour; pinned to one core
# where a timing is quoted).
PIN := OMP_NUM_THREADS=1 taskset -c 0
SO3 := $(BIN)/so3loco

results-srb: install
	$(PIN) $(SO3) paper-fig3 --out results/fig3 --quiet
	$(PIN) $(SO3) bench nmpc --quiet --json results/bench_nmpc.json
	$(SO3) bench gaits --quiet --json results/srb_gaits.json
	$(SO3) bench weights --quiet --json results/weights.json

results-articulated: install
	$(SO3) rollout Quadruped-v0 --gait trot --speed 1.5 --push 100 --episodes 20 --seconds 20 \
		--quiet --out results/articulated_trot_push
	$(SO3) bench gaits --fidelity articulated --episodes 10 --seconds 20 --quiet \
		--json results/articulated_gaits.json
	$(PIN) $(SO3) bench env Quadruped-v0 --speed 1.5 --steps 1000 --repeats 10 \
		--json results/bench_env_quadruped.json

results-learning: install-test
	$(PIN) $(SO3) train dagger QuadrupedSRB-v0 --speed 1.5 --push 100 --rounds 8 --episodes 5 --net-arch 64,64 \
		--out runs/dagger --quiet
	$(PIN) $(SO3) eval runs/dagger/student.zip QuadrupedSRB-v0 --episodes 20 --quiet \
		--json results/learning/dagger_eval.json
	$(PIN) $(SO3) train bc QuadrupedSRB-v0 --speed 1.5 --push 100 --episodes 40 \
		--out runs/bc --quiet
	$(PIN) $(SO3) eval runs/bc/student.zip QuadrupedSRB-v0 --episodes 20 --quiet \
		--json results/learning/bc_eval.json

MISMATCH := --speed 1.0 --seconds 10 --mass-scale 1.3 --friction 0.4

# about 45 minutes on 2 cores: residual PPO, PPO from scratch, both evaluated, the curves
results-residual: install-test
	$(SO3) train residual Quadruped-v0 $(MISMATCH) --timesteps 300000 --out runs/residual_ppo --quiet
	$(SO3) train residual Quadruped-v0 $(MISMATCH) --timesteps 300000 --action-mode grf \
		--out runs/scratch_ppo --quiet
	$(SO3) eval runs/residual_ppo Quadruped-v0 --episodes 20 --push 0 $(MISMATCH) --quiet \
		--json results/learning/residual_eval.json
	$(SO3) eval runs/scratch_ppo Quadruped-v0 --episodes 20 --push 0 $(MISMATCH) --quiet \
		--json results/learning/scratch_eval.json
	$(SO3) plot-learning --rl runs/residual_ppo runs/scratch_ppo --dagger runs/dagger \
		--out results/learning/curves.png

.PHONY: results-srb results-articulated results-learning results-residual
