# ugvbench: `make test` and `make reproduce-small` set up .venv themselves when missing, from the
# lock file: the exact versions (and hashes) of every package, runtime, dev and the ray extra.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
LOCK := requirements.lock
# the lock is resolved for this interpreter line (pip-compile resolves for the running Python)
LOCK_PYTHON := 3.11
LOCK_STAMP := $(VENV)/.ugvbench-lock
STAMP := $(VENV)/.ugvbench-installed
# the tool that makes the lock, itself pinned; it lives in its own venv
LOCK_TOOLS := pip-tools==7.5.2
LOCK_VENV := .venv-lock
LOCK_FLAGS := --quiet --extra dev --extra ray --all-build-deps --allow-unsafe --generate-hashes \
	--strip-extras --no-emit-index-url --no-emit-find-links --constraint lock-pins.txt

EXPERIMENTS := main-comparison generalisation-1 generalisation-2 mobile-vs-fixed-bs ga-ablation reward-sensitivity ugv-scaling validation-spread
RESULTS ?= results

.PHONY: venv lock lock-upgrade check-lock test test-slow test-ray lint format docs-tables bench figures \
	report reproduce-small clean

# a new lock makes a new venv: packages of the old lock never linger
$(LOCK_STAMP): $(LOCK)
	@$(PYTHON) -c 'import sys; sys.exit(f"{sys.version_info[0]}.{sys.version_info[1]}" != "$(LOCK_PYTHON)")' \
		|| { echo "$(LOCK) is for Python $(LOCK_PYTHON); $(PYTHON) is $$($(PYTHON) --version)." \
		"Run make with PYTHON=python$(LOCK_PYTHON), or run 'make lock' with this Python." >&2; exit 1; }
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK)
	touch $(LOCK_STAMP)

# ugvbench itself, editable, built with the locked setuptools
$(STAMP): $(LOCK_STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $(STAMP)

venv: $(STAMP)

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# pyproject.toml and the lock agree, and the venv holds exactly the locked versions
check-lock: venv
	$(BIN)/ugvbench check-lock

test: lint check-lock
	$(BIN)/python -m pytest -q -n auto --dist worksteal

# the slow tier: every learning test, the longest whole-report, bundle and sensitivity tests,
# kills and signals; kept out of `make test` (the fast tier, meant to stay under 4 minutes on
# 2 cores, every module still exercised); CI runs both (.ci/run)
test-slow: venv
	$(BIN)/python -m pytest -q -n auto --dist worksteal -m slow

# the Ray backend against a real Ray head on 127.0.0.1, in a loopback-only network namespace
# (Ray binds the machine's interface address otherwise); needs root or user namespaces
test-ray: venv
	unshare -n sh -c 'ip link set lo up && $(BIN)/python -m pytest -q -m ray'

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# the four paper experiments, the GA ablation and the validation on simple_spread at the small
# scale (resumes: finished runs are skipped), then every figure, the claims tables and the
# validation table in $(RESULTS)/report/ (report.md, report.html)
reproduce-small: venv
	for e in $(EXPERIMENTS); do $(BIN)/ugvbench run $$e --scale small --results $(RESULTS) || exit 1; done
	$(BIN)/ugvbench status --results $(RESULTS)
	$(BIN)/ugvbench report --results $(RESULTS) --scale small

# the docs' tables of defaults (docs/environment.md, docs/algorithms.md), from the field
# declarations; a test fails while they are stale
docs-tables: venv
	$(BIN)/python -m ugvbench.docs_tables

bench: venv
	$(BIN)/ugvbench bench env

figures: venv
	$(BIN)/ugvbench render radio-map --out figures

# the report of whatever $(RESULTS) holds (the largest scale stored per experiment)
report: venv
	$(BIN)/ugvbench report --results $(RESULTS)

# regenerate the lock after changing a dependency in pyproject.toml: existing pins are kept
# where pyproject.toml still admits them; lock-upgrade moves every package to its newest release
lock: $(LOCK_VENV)/bin/pip-compile
	CUSTOM_COMPILE_COMMAND="make lock" $(LOCK_VENV)/bin/pip-compile $(LOCK_FLAGS) \
		--output-file $(LOCK) pyproject.toml

lock-upgrade: $(LOCK_VENV)/bin/pip-compile
	CUSTOM_COMPILE_COMMAND="make lock-upgrade" $(LOCK_VENV)/bin/pip-compile $(LOCK_FLAGS) \
		--upgrade --output-file $(LOCK) pyproject.toml

$(LOCK_VENV)/bin/pip-compile:
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet $(LOCK_TOOLS)

clean:
	rm -rf $(VENV) $(LOCK_VENV) .pytest_cache .ruff_cache figures
