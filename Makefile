# make demo  — set up .venv if needed, install the pinned project, run the main job
# make test  — set up .venv if needed, install the pinned project, run lint, types and tests
# make lock  — re-resolve requirements.lock from pyproject.toml (needs network to PyPI)
# make anchor — build .venv-anchor, PlaCo's own environment for the torque-level anchor (apart from .venv)

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test quick lint typecheck unit bench pictures install system lock clean anchor

# The main job: the scenario suite (box-sweep, joint-limits, gimbal-lock, out-of-reach and the
# occlusion ones, 12-18 s each), the closed loop once per scenario and null-space variant, one
# table and the goals (about 4 minutes on a 2-core machine: 9360 frames, the runs side by side,
# one process per core). The original orbits' comparison is in `make pictures`.
demo: install
	$(BIN)/ivr-pin compare --suite --out out/demo

test: install lint typecheck unit

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: install
	$(BIN)/mypy

unit: install
	$(BIN)/pytest -n auto --dist loadfile

# The inner loop: tests/unit only (no MuJoCo world, no command line), about 75 s on 2 cores.
quick: install
	$(BIN)/pytest -n auto -m "not slow" -q

bench: install
	$(BIN)/ivr-pin bench --json out/bench/bench.json

# The README's pictures, from the command line's own runs (about 10 minutes).
pictures: install
	$(BIN)/ivr-pin compare --suite --out out/pictures/suite
	$(BIN)/ivr-pin compare --duration 30 --out out/pictures/compare
	$(BIN)/ivr-pin track --duration 30 --gains report --out out/pictures/track-report
	$(BIN)/ivr-pin render --out out/pictures/views --q 0.3 0.5 -0.4 0.8 --t 4 --detections
	$(BIN)/ivr-pin track --scenario sim/scenarios/box-sweep.toml --variant qp-strict --duration 8 --out out/pictures/recorded --record out/pictures/recorded/run.rrd
	bash scripts/recording-screenshot out/pictures/recorded/run.rrd out/pictures/recorded/viewer.png
	mkdir -p docs
	cp out/pictures/views/views.png docs/views.png
	cp out/pictures/suite/suite.png docs/suite.png
	cp out/pictures/compare/none/tracking.png docs/tracking-default.png
	cp out/pictures/track-report/tracking.png docs/tracking-report.png
	cp out/pictures/recorded/viewer.png docs/recording.png

install: $(STAMP)

system:
	bash scripts/install-system-packages

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# Re-installs whenever the lock or the project metadata change.
$(STAMP): requirements.lock pyproject.toml | $(BIN)/python
	@$(MAKE) --no-print-directory system
	$(BIN)/python -m pip install --quiet --quiet --requirement requirements.lock
	$(BIN)/python -m pip install --quiet --quiet --no-deps --no-build-isolation --editable .
	touch $(STAMP)

lock: | $(BIN)/python
	$(BIN)/python -m pip install --quiet uv
	$(BIN)/uv pip compile pyproject.toml --extra test --extra bench --output-file requirements.lock \
		--python-version 3.11 --python-platform x86_64-unknown-linux-gnu

# PlaCo's DynamicsSolver (anchors/placo_dynamics.py) pins pin 3.8.0, so it lives in a venv of its
# own (ANCHOR_VENV, default .venv-anchor), never in .venv; rebuilt when its requirements change.
anchor:
	bash scripts/make-anchor-env

clean:
	rm -rf $(VENV) build dist .pytest_cache .mypy_cache .ruff_cache
