# ugvbench: `make test` and (later) `make reproduce-small` set up .venv themselves when missing.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.ugvbench-installed
# torch first, pinned to the CPU build on local disk; a bare `torch` would pull a CUDA build
TORCH ?= torch==2.13.0

EXPERIMENTS := main-comparison generalisation-1 generalisation-2 mobile-vs-fixed-bs
RESULTS ?= results

.PHONY: venv test test-ray lint format bench figures report reproduce-small clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q

# the Ray backend against a real Ray head on 127.0.0.1, in a loopback-only network namespace
# (Ray binds the machine's interface address otherwise); needs root or user namespaces
test-ray: venv
	$(BIN)/python -m pip install --quiet -e '.[dev,ray]'
	unshare -n sh -c 'ip link set lo up && $(BIN)/python -m pytest -q -m ray'

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# all four paper experiments at the small scale (resumes: finished runs are skipped), then
# every figure and the claims table in $(RESULTS)/report/ (report.md, report.html)
reproduce-small: venv
	for e in $(EXPERIMENTS); do $(BIN)/ugvbench run $$e --scale small --results $(RESULTS) || exit 1; done
	$(BIN)/ugvbench status --results $(RESULTS)
	$(BIN)/ugvbench report --results $(RESULTS) --scale small

bench: venv
	$(BIN)/ugvbench bench env

figures: venv
	$(BIN)/ugvbench render radio-map --out figures

# the report of whatever $(RESULTS) holds (the largest scale stored per experiment)
report: venv
	$(BIN)/ugvbench report --results $(RESULTS)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache figures
