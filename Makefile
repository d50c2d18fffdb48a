# Two commands set everything up on a fresh machine: `make demo` and `make test`.
# Both build the virtual environment (.venv) first if it is missing or out of date.

PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.semmap-installed
# pip flags for the environment build; outside this workplace add the PyTorch CPU index, e.g.
#   make test PIP_FLAGS="--extra-index-url https://download.pytorch.org/whl/cpu"
PIP_FLAGS ?=
# Test worker processes (pytest-xdist): one per core of the 2-core machines; TEST_WORKERS=0 runs in one process.
TEST_WORKERS ?= 2

.PHONY: all demo test test-fast bench reports env lock clean

all: test

$(STAMP): requirements.lock pyproject.toml .ci/system-deps.sh
	@bash .ci/system-deps.sh
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "semmap: $(PYTHON) not found; install Python 3.11 or run make PYTHON=/path/to/python3.11" >&2; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check $(PIP_FLAGS) -r requirements.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@$(BIN)/python -c "import open3d, semmap, torch; assert torch.version.cuda is None, 'torch is a CUDA build'" \
		|| { echo "semmap: the environment was built but does not import, or torch is not the CPU build; see environment.md" >&2; exit 1; }
	@touch $(STAMP)

env: $(STAMP)

# The main job on the embedded default scene (twin miniroom:1): render, register, map, detect, score, record;
# then the OMQ breakdown of its results.json, scored as benchbot_eval would.
demo: $(STAMP)
	$(BIN)/semmap run hydra.run.dir=outputs/demo
	$(BIN)/semmap eval outputs/demo/results.json --per-class

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal

# The tests without the slow marker (end-to-end runs, notebooks, Ray, faults, determinism): a quick check while
# editing; make test (CI's) runs everything.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal -m "not slow"

bench: $(STAMP)
	$(BIN)/python experiments/bench_omq.py
	$(BIN)/python experiments/bench_render.py
	$(BIN)/python experiments/bench_mapping.py
	$(BIN)/python experiments/bench_registration.py
	$(BIN)/python experiments/bench_detection.py

# Every table in reports/ and docs/ regenerated from the CSV results it names.
reports: $(STAMP)
	$(BIN)/python experiments/make_reports.py

# Re-resolve the pins in pyproject.toml into requirements.lock (needs the package registry).
lock:
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet $(PIP_FLAGS) setuptools==84.2.1 -e ".[test]"
	.venv-lock/bin/python -m pip freeze --exclude-editable --all | grep -v '^semmap' > requirements.lock
	rm -rf .venv-lock

clean:
	rm -rf $(VENV) outputs .pytest_cache
