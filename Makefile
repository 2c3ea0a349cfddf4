# rcdpr-env developer entry points. Every target is safe to re-run.

VENV      ?= .venv
PY         = $(VENV)/bin/python
PYTHON    ?= python3
STAMP      = $(VENV)/.installed
BM_VENV   ?= .venv-benchmarl
BM_STAMP   = $(BM_VENV)/.installed
RL_VENV   ?= .venv-rllib
RL_STAMP   = $(RL_VENV)/.installed
DOCS_VENV ?= .venv-docs
DOCS_STAMP = $(DOCS_VENV)/.installed
DOCS_OUT  ?= build/docs
MUJOCO_GL ?= egl
RESULTS   ?= results
# pytest-xdist workers for the long passes of `make test` (tests write only under their
# own tmp_path, so they can run side by side; those marked xdist_group share a worker);
# PYTEST_WORKERS=1 runs them in one process.
PYTEST_WORKERS ?= 2
XDIST      = $(if $(filter 1,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadgroup)

.PHONY: install install-benchmarl install-rllib install-docs lock test test-benchmarl test-rllib test-equivalence test-docs test-fast test-explore lint format demo bench docs docs-blocks docs-media docs-results clean distclean

install: $(STAMP)

# BenchMARL pins an older TorchRL than the main venv's and needs torchvision: a venv of
# its own (constraints-benchmarl.txt says why its torch differs).
install-benchmarl: $(BM_STAMP)

# Ray RLlib (engine: rllib) pins gymnasium==1.2.2: a venv of its own, with the main
# venv's extras too, so that the suite also runs on gymnasium 1.2.x there.
install-rllib: $(RL_STAMP)

# The documentation site's builder (Sphinx, furo, MyST) and its browser test (selenium),
# with the train extra so that autodoc imports every public module and dev for the test:
# a venv of its own, so that the main lock stays what it is.
install-docs: $(DOCS_STAMP)

# Each venv installs from its lock, requirements/NAME.txt: every package it holds, pip
# included, at one version. Only `make lock` writes the locks: for each venv a fresh
# resolution of pyproject.toml's ranges (the venv's extras) under its constraints file
# (the torch pins), installed into a new venv and frozen. A venv is made anew when its
# lock or pyproject.toml changes (the locked pip, then the lock and this checkout,
# editable) and must then hold exactly its lock: anything else fails, such as a
# dependency that pyproject.toml gained without a `make lock`.
#
# $(call venv,NAME,FOLDER,EXTRAS,CONSTRAINTS) defines FOLDER/.installed and lock-NAME;
# a new venv is one more such line below, and its install target.
empty :=
space := $(empty) $(empty)
comma := ,
define venv
LOCKS += lock-$(1)

$(2)/.installed: requirements/$(1).txt pyproject.toml
	rm -rf $(2)
	$(PYTHON) -m venv $(2)
	$(2)/bin/python -m pip install -c requirements/$(1).txt pip
	$(2)/bin/python -m pip install -r requirements/$(1).txt -e ".[$(subst $(space),$(comma),$(3))]"
	$(2)/bin/python -m pip freeze --all --exclude-editable > $(2)/.frozen
	grep -v '^#' requirements/$(1).txt | diff -u --label requirements/$(1).txt --label $(2) - $(2)/.frozen \
		|| { echo "$(2) is not its lock (diff above): run make lock if pyproject.toml changed" >&2; exit 1; }
	touch $$@

lock-$(1):
	rm -rf build/lock/$(1)
	$(PYTHON) -m venv build/lock/$(1)
	build/lock/$(1)/bin/python -m pip install $(if $(4),-c $(4)) -e ".[$(subst $(space),$(comma),$(3))]"
	{ echo "# requirements/$(1).txt, the lock of $(2): written by \`make lock\`, never by hand."; \
	  build/lock/$(1)/bin/python -c "import platform as p; print('# It is \`pip freeze --all --exclude-editable\` of a fresh venv ({} {}, {} {})'.format(p.python_implementation(), p.python_version(), p.system(), p.machine()))"; \
	  echo "# after \`pip install $(if $(4),-c $(4) )-e .[$(subst $(space),$(comma),$(3))]\`."; \
	  build/lock/$(1)/bin/python -m pip freeze --all --exclude-editable; } > requirements/$(1).txt.new
	mv requirements/$(1).txt.new requirements/$(1).txt
	rm -rf build/lock/$(1)
endef

$(eval $(call venv,main,$(VENV),train interop export bench dev,constraints.txt))
$(eval $(call venv,benchmarl,$(BM_VENV),benchmarl dev,constraints-benchmarl.txt))
$(eval $(call venv,rllib,$(RL_VENV),train interop rllib dev,constraints-rllib.txt))
$(eval $(call venv,docs,$(DOCS_VENV),train docs dev,constraints.txt))

# Every lock afresh (then `make install` and the others re-make their venvs).
lock: $(LOCKS)
.PHONY: $(LOCKS)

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
test: install test-benchmarl test-rllib test-equivalence test-docs  # then the suite on the compiled backend (default), and the backend's tests on the numpy reference (OSQP; slow runs included, CLI runs not: see the cli marker)
	MUJOCO_GL=$(MUJOCO_GL) $(PY) -m pytest $(XDIST)
	MUJOCO_GL=$(MUJOCO_GL) RCDPR_BACKEND=numpy $(PY) -m pytest $(XDIST) -m "not cli" $(BACKEND_TESTS)

# numpy runs SIMD kernels of its own for sin, cos, arctan2, exp, ..., picked by the CPU,
# and OpenBLAS picks its kernels by the CPU too, where numba calls libm and compiles its
# own loops: the tests marked equivalence (numba kernels against the numpy code they
# mirror) run again with both held to the x86-64 baseline, as on a host without AVX2 or
# AVX-512. BASELINE_CPU turns off numpy's whole x86 dispatch list (that of the locked
# numpy; the check before the tests fails if a name is unknown or a ufunc still
# dispatches) and puts OpenBLAS on its Nehalem (SSE4.2) kernels.
BASELINE_CPU = NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Nehalem

test-equivalence: install
	$(BASELINE_CPU) $(PY) -W error::ImportWarning -c "from numpy.lib.introspect import opt_func_info; \
		left = {t['current'] for f in opt_func_info().values() for t in f.values()}; \
		assert all(c.startswith('baseline') for c in left), f'numpy still dispatches: {left}'"
	MUJOCO_GL=$(MUJOCO_GL) $(BASELINE_CPU) $(PY) -m pytest $(XDIST) -m equivalence $(BACKEND_TESTS)

test-benchmarl: install-benchmarl
	MUJOCO_GL=$(MUJOCO_GL) $(BM_VENV)/bin/python -m pytest tests/clients/test_benchmarl.py

# The RLlib engine on a two-node Ray cluster (loopback), then the tests of the code that
# meets Gymnasium, without the slow ones, on gymnasium 1.2.x (RLlib's pin).
test-rllib: install-rllib
	MUJOCO_GL=$(MUJOCO_GL) $(RL_VENV)/bin/python -m pytest -m "not slow" tests/rllib
	MUJOCO_GL=$(MUJOCO_GL) $(RL_VENV)/bin/python -m pytest $(XDIST) -m "not slow" $(GYM_API_TESTS)

# The site, built (make docs), in a real headless browser (Debian's chromium and
# chromium-driver; without them the test skips, unless RCDPR_REQUIRE_BROWSER=1, as in CI).
test-docs: docs
	RCDPR_DOCS_SITE=$(DOCS_OUT)/html $(DOCS_VENV)/bin/python -m pytest tests/docs/test_site.py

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

# The documentation site into $(DOCS_OUT)/html, warnings as errors. The task pages and
# the env card are generated from the code at build time (docs/_ext/rcdpr_docs.py).
docs: install-docs
	MUJOCO_GL=$(MUJOCO_GL) $(DOCS_VENV)/bin/python -m sphinx -W --keep-going -b html -d $(DOCS_OUT)/doctrees docs $(DOCS_OUT)/html

# The generated blocks of README.md and docs/*.md (between <!-- NAME:start --> and
# <!-- NAME:end --> markers: the task table, the benchmark results); a test fails while
# they are stale.
docs-blocks: install
	$(PY) docs/_ext/rcdpr_docs.py blocks

# The clips of the task pages (docs/media/TASK.gif) and the teleoperation screenshot
# (docs/figures/teleop.png: rcdpr-teleop under Xvfb, keys from xdotool); minutes.
docs-media: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) docs/_ext/media.py clips
	$(PY) docs/_ext/media.py teleop

# The evaluations behind the results pages: rcdpr-eval of the shipped policies against
# every baseline on the held-out seeds 1000-1004 (docs/results/TASK.json), those of the
# robust-transport tasks with the privileged shape oracle on seeds 6000-6019
# (docs/results/robust/TASK.json), then the blocks; an hour or so on 2 cores.
docs-results: install
	MUJOCO_GL=$(MUJOCO_GL) $(PY) docs/_ext/rcdpr_docs.py results
	MUJOCO_GL=$(MUJOCO_GL) $(PY) docs/_ext/rcdpr_docs.py results --robust
	$(PY) docs/_ext/rcdpr_docs.py blocks

clean:
	rm -rf results runs build dist .pytest_cache .mypy_cache .ruff_cache .hypothesis
	rm -rf docs/tasks docs/env-card*.md docs/api/generated  # generated by make docs
	rm -rf *.egg-info
	find . -path ./$(VENV) -prune -o -path ./.git -prune -o \
		-type d -name __pycache__ -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) $(BM_VENV) $(RL_VENV) $(DOCS_VENV)
