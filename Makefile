# rcdpr-env developer entry points. Every target is safe to re-run.

VENV      ?= .venv
PY         = $(VENV)/bin/python
PYTHON    ?= python3
STAMP      = $(VENV)/.installed
MUJOCO_GL ?= egl
RESULTS   ?= results

.PHONY: install test test-fast test-explore lint format demo bench clean distclean

install: $(STAMP)

# The venv is created only if it is missing (order-only prerequisite below,
# so its mtime never triggers a reinstall).
$(PY):
	$(PYTHON) -m venv $(VENV)

# Re-installs only when pyproject.toml or constraints.txt change.
$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install -c constraints.txt -e ".[train,interop,dev]"
	touch $@

# Full suite, slow physics runs included: CI runs exactly this.
test: install  # the whole suite on the compiled backend (default), then on the numpy reference
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m pytest
	MUJOCO_GL=$(MUJOCO_GL) RCDPR_BACKEND=numpy $(PY) -m pytest

test-fast: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m pytest -m "not slow"

# Property tests on fresh random examples (the suite itself runs a fixed sequence), with
# more examples for the maths core: a soak run that looks for new counterexamples.
test-explore: install
	MUJOCO_GL=$(MUJOCO_GL) RCDPR_CORE_EXAMPLES=$${RCDPR_CORE_EXAMPLES:-500} \
		$(PY) -m pytest -m "not slow" --hypothesis-profile=explore tests/core tests/sim tests/envs/test_validation.py

lint: install
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

format: install
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

demo: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m rcdpr_train.demo --out $(RESULTS)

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
	rm -rf $(VENV)
