# The one developer interface. `make test` and `make train` create the virtual environment
# themselves on a fresh machine (only Python and pip needed).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export RL_WARNINGS := 0
export PYTHONWARNINGS := ignore::DeprecationWarning

PAPER_DIR ?= outputs/paper
QUICK_DIR ?= outputs/paper-quick
BUDGET_DIR ?= outputs/budget
ABLATION_DIR ?= outputs/ablation
DQN_DIR   ?= outputs/dqn
GEN_DIR   ?= outputs/generalist/shipped
LAUNCHER  ?= hydra/launcher=joblib

.PHONY: install test test-slow train plan plan-paper paper paper-quick budget ablation results dqn-table generalist generalist-tune generalist-table report tb bench lint format clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first, pinned, so pip takes the local CPU wheel instead of downloading a CUDA build
	$(PY) -m pip install -q "torch==2.13.0" || $(PY) -m pip install -q "torch>=2.9,<2.14"
	$(PY) -m pip install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install the package with its dev tools

test: $(STAMP)  ## the fast test suite (what CI runs), one worker per core
	$(PY) -m pytest -n auto

test-slow: $(STAMP)  ## the slow tests too
	$(PY) -m pytest -n auto -m "slow or not slow"

train: $(STAMP)  ## the paper's system on 8x8, 2 UAVs, local networks, 5 seeds, 10 episodes (a few minutes)
	$(PY) -m uavswarm.train map=8x8 uavs=2 mode=local episodes=10 $(ARGS)

plan: $(STAMP)  ## every planner on one case, e.g. make plan ARGS="map=9x9 uavs=3"
	$(PY) -m uavswarm.plan -m planner=optimal,greedy,partition,boustrophedon,stc,darp,improve $(ARGS)

plan-paper: $(STAMP)  ## every planner on the paper's 15 cases (outputs/plan-multirun/...)
	$(PY) -m uavswarm.plan -m planner=optimal,greedy,partition,boustrophedon map=5x5,6x6,7x7,8x8,9x9 uavs=1,2,3 $(ARGS)

paper: $(STAMP)  ## the paper's grid: 50 jobs x 5 seeds through joblib (one job per core), then the report
	$(PY) -m uavswarm.train -m +sweep=paper $(LAUNCHER) hydra.sweep.dir=$(PAPER_DIR) $(ARGS)
	$(PY) -m uavswarm.report $(PAPER_DIR)

paper-quick: $(STAMP)  ## the same grid on a small budget (about 5 min on 2 cores), then the report
	$(PY) -m uavswarm.train -m +sweep=paper_quick $(LAUNCHER) hydra.sweep.dir=$(QUICK_DIR) $(ARGS)
	$(PY) -m uavswarm.report $(QUICK_DIR)

budget: $(STAMP)  ## the flight-budget experiment: 5x5 and 6x6 at 100, 200, 400 cycles (60 jobs), beside the paper sweep's 1000
	$(PY) -m uavswarm.train -m +sweep=budget $(LAUNCHER) hydra.sweep.dir=$(BUDGET_DIR) $(ARGS)
	$(PY) -m uavswarm.budget $(BUDGET_DIR) $(wildcard $(PAPER_DIR))

ablation: $(STAMP)  ## the nine fidelity switches undone one at a time and all together, 5x5 and 6x6, 2 global UAVs (20 jobs)
	$(PY) -m uavswarm.train -m +sweep=ablation $(LAUNCHER) hydra.sweep.dir=$(ABLATION_DIR) $(ARGS)
	$(PY) -m uavswarm.ablation $(ABLATION_DIR) $(PAPER_DIR)

results: $(STAMP)  ## the reports of make paper, budget and ablation, copied into docs/results/ (tables, statistics, figures) and the README's tables
	test -d $(PAPER_DIR)/planners || $(PY) -m uavswarm.plan -m planner=optimal map=5x5,6x6,7x7,8x8,9x9 uavs=1,2,3 hydra.sweep.dir=$(PAPER_DIR)/planners
	$(PY) -m uavswarm.report $(PAPER_DIR)
	$(PY) -m uavswarm.budget $(BUDGET_DIR) $(wildcard $(PAPER_DIR))
	$(PY) -m uavswarm.ablation $(ABLATION_DIR) $(PAPER_DIR)
	$(PY) -m uavswarm.publish $(PAPER_DIR) $(BUDGET_DIR) $(ABLATION_DIR) --to docs/results --readme README.md

dqn-table: $(STAMP)  ## the DQN on the 15 paper cases, both modes (25 jobs), the optima, then the comparison table
	test -d $(DQN_DIR)/planners || $(PY) -m uavswarm.plan -m planner=optimal map=5x5,6x6,7x7,8x8,9x9 uavs=1,2,3 \
		hydra.sweep.dir=$(DQN_DIR)/planners
	$(PY) -m uavswarm.train -m +sweep=dqn $(LAUNCHER) hydra.sweep.dir=$(DQN_DIR) $(ARGS)
	$(PY) -m uavswarm.compare $(DQN_DIR) $(if $(wildcard $(PAPER_DIR)),--paper $(PAPER_DIR),$(if $(wildcard $(QUICK_DIR)),--paper $(QUICK_DIR)))

generalist: $(STAMP)  ## train the generalist policy (resumable), then ship its weights as uavswarm/data/generalist.pt
	$(PY) -m uavswarm.generalist out=$(GEN_DIR) $(ARGS)
	mkdir -p uavswarm/data && cp $(GEN_DIR)/generalist.pt uavswarm/data/generalist.pt

TUNE_DIR  ?= outputs/generalist/tune
PAPER_CASES := $(foreach m,5x5 6x6 7x7 8x8 9x9,$(foreach u,1 2 3,paper-$(m)-$(u)uav))

generalist-tune: $(STAMP)  ## fine-tune the shipped generalist on the paper's 25 configurations (search and imitation), then docs/generalist/tuned.md
	for c in $(PAPER_CASES); do $(PY) -m uavswarm.generalist init=uavswarm/data/generalist.pt tune_map=$$c out=$(TUNE_DIR)/$$c $(ARGS) || exit 1; done
	for c in $(filter-out %-1uav,$(PAPER_CASES)); do $(PY) -m uavswarm.generalist init=uavswarm/data/generalist.pt tune_map=$$c tune_mode=local out=$(TUNE_DIR)/$$c-local $(ARGS) || exit 1; done
	$(PY) -m uavswarm.planners.generalist_tuned --runs $(TUNE_DIR)

generalist-table: $(STAMP)  ## the policy beside the optimum and the heuristics on the test maps and paper cases (docs/generalist/table.md)
	test -f docs/generalist/baselines.csv || $(PY) -m uavswarm.planners.baselines --planners optimal,greedy,partition,boustrophedon,stc,darp,improve
	$(PY) -m uavswarm.planners.generalist_table $(ARGS)
	$(PY) -m uavswarm.compare --generalist docs/generalist/table.csv $(if $(wildcard $(PAPER_DIR)),--paper $(PAPER_DIR))

report: $(STAMP)  ## table, statistics and figures of a sweep: make report DIR=outputs/paper-quick
	$(PY) -m uavswarm.report $(or $(DIR),$(PAPER_DIR))

tb: $(STAMP)  ## TensorBoard on outputs/
	$(VENV)/bin/tensorboard --logdir outputs

bench: $(STAMP)  ## speed figures (environment, training)
	$(PY) -m uavswarm.bench $(ARGS)

lint: $(STAMP)  ## ruff
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
