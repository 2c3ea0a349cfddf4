# rcdpr-env developer entry points. Every target is safe to re-run.

VENV      ?= .venv
PY         = $(VENV)/bin/python
PYTHON    ?= python3
STAMP      = $(VENV)/.installed
BM_VENV   ?= .venv-benchmarl
BM_STAMP   = $(BM_VENV)/.installed
RL_VENV   ?= .venv-rllib
RL_STAMP   = $(RL_VENV)/.installed
MUJOCO_GL ?= egl
RESULTS   ?= results
# pytest-xdist workers for the long passes of `make test` (tests write only under their
# own tmp_path, so they can run side by side; those marked xdist_group share a worker);
# PYTEST_WORKERS=1 runs them in one process.
PYTEST_WORKERS ?= 2
XDIST      = $(if $(filter 1,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadgroup)

.PHONY: install install-benchmarl install-rllib test test-benchmarl test-rllib test-fast test-explore lint format demo bench clean distclean

install: $(STAMP)

# The venv is created only if it is missing (order-only prerequisite below,
# so its mtime never triggers a reinstall).
$(PY):
	$(PYTHON) -m venv $(VENV)

# Re-installs only when pyproject.toml or constraints.txt change.
$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install -c constraints.txt -e ".[train,interop,dev]"
	touch $@

# BenchMARL pins an older TorchRL than the main venv's and needs torchvision: a venv of
# its own (constraints-benchmarl.txt says why its torch differs).
install-benchmarl: $(BM_STAMP)

$(BM_STAMP): pyproject.toml constraints-benchmarl.txt
	[ -x $(BM_VENV)/bin/python ] || $(PYTHON) -m venv $(BM_VENV)
	$(BM_VENV)/bin/python -m pip install -c constraints-benchmarl.txt -e ".[benchmarl,dev]"
	touch $@

# Ray RLlib (engine: rllib) pins gymnasium==1.2.2: a venv of its own, with the main
# venv's extras too, so that the suite also runs on gymnasium 1.2.x there.
install-rllib: $(RL_STAMP)

$(RL_STAMP): pyproject.toml constraints-rllib.txt
	[ -x $(RL_VENV)/bin/python ] || $(PYTHON) -m venv $(RL_VENV)
	$(RL_VENV)/bin/python -m pip install -c constraints-rllib.txt -e ".[train,interop,rllib,dev]"
	touch $@

# Tests of the code under the env API (the maths core, the simulator, the envs and the
# baselines, which is where the two backends differ), for the numpy pass below: the
# training, client and CLI code above it sees only the env API, so the compiled pass
# covers it.
BACKEND_TESTS = tests/core tests/sim tests/envs tests/agents tests/test_config.py
# Tests of the code that meets Gymnasium, PettingZoo or stable-baselines3 (the envs, the
# training code, the clients, loading policies), for the pass on RLlib's gymnasium pin:
# the maths core and the simulator import neither.
GYM_API_TESTS = tests/envs tests/train tests/clients tests/agents/test_safe_load.py tests/test_config.py

# Full suite, slow physics runs included: CI runs exactly this.
test: install test-benchmarl test-rllib  # then the suite on the compiled backend (default), and the backend's tests on the numpy reference (OSQP; slow runs included, CLI runs not: see the cli marker)
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m pytest $(XDIST)
	MUJOCO_GL=$(MUJOCO_GL) RCDPR_BACKEND=numpy $(PY) -m pytest $(XDIST) -m "not cli" $(BACKEND_TESTS)

test-benchmarl: install-benchmarl
	MUJOCO_GL=$(MUJOCO_GL) $(BM_VENV)/bin/python -m pytest tests/clients/test_benchmarl.py

# The RLlib engine on a two-node Ray cluster (loopback), then the tests of the code that
# meets Gymnasium, without the slow ones, on gymnasium 1.2.x (RLlib's pin).
test-rllib: install-rllib
	MUJOCO_GL=$(MUJOCO_GL) $(RL_VENV)/bin/python -m pytest -m "not slow" tests/rllib
	MUJOCO_GL=$(MUJOCO_GL) $(RL_VENV)/bin/python -m pytest $(XDIST) -m "not slow" $(GYM_API_TESTS)

test-fast: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m pytest -m "not slow"

# Property tests on fresh random examples (the suite itself runs a fixed sequence), with
# more examples for the maths core: a soak run that looks for new counterexamples.
test-explore: install
	MUJOCO_GL=$(MUJOCO_GL) RCDPR_CORE_EXAMPLES=$${RCDPR_CORE_EXAMPLES:-500} \
		RCDPR_FUZZ_EXAMPLES=$${RCDPR_FUZZ_EXAMPLES:-300} $(PY) -m pytest -m "not slow" \
		--hypothesis-profile=explore tests/core tests/sim tests/envs/test_validation.py \
		tests/train/test_cli_fuzz.py

lint: install
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

format: install
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

demo: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m rcdpr_train.apps.demo --out $(RESULTS)

bench: install
	@set -e; for f in benchmarks/*.py; do \
		[ -e "$$f" ] || { echo "no benchmarks/*.py yet"; break; }; \
		echo "== $$f"; \
		MUJOCO_GL=$(MUJOCO_GL) $(PY) "$$f"; \
	done

clean:
	rm -rf results runs build dist .pytest_cache .mypy_cache .ruff_cache .hypothesis
	rm -rf *.egg-info
	find . -path ./$(VENV) -prune -o -path ./.git -prune -o \
		-type d -name __pycache__ -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) $(BM_VENV) $(RL_VENV)
