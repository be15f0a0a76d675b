# Two commands do everything: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo

.PHONY: demo test install lint bench docs clean soak faults browser fuzz

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python setup.cfg pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test,gui,docs]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	QT_QPA_PLATFORM=offscreen $(BIN)/rover-bench run ramp_pitch --out $(OUT)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy

# The tests, then the mission's CI suite (ramp_pitch, three_wheel_roll, slip_ramp in HIL; two jobs) and the
# fault catalogue's CI subset (one job: its criteria time what the onboard notices) through the console
# script as a user's CI runs them; each suite's folder (index.html, report pages, suite.json, junit.xml) is
# kept as the CI artifact: out/suites/ci/ and out/suites/faults_ci/. A failing run fails make test: one
# seed gives one verdict in HIL (docs/results/devices.md#one-seed-in-hil-five-runs).
test: lint browser
	QT_QPA_PLATFORM=offscreen $(BIN)/python -m pytest -n auto --durations=15
	CI=true QT_QPA_PLATFORM=offscreen $(BIN)/rover-bench run --suite ci --jobs 2 --out out/suites/ci
	CI=true $(BIN)/rover-bench run --suite faults_ci --jobs 1 --out out/suites/faults_ci

# Headless Chromium for the report's browser test (tests/scenarios/report): Debian's chromium and
# chromium-driver, installed when missing (as root; the package lists fetched only if the install needs them).
browser:
	@if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then \
		echo "installing chromium and chromium-driver (apt-get) for the report's browser test"; \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1 || \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver \
			>/dev/null; }; \
	fi

# The whole fault catalogue (one run per fault kind, about 20 minutes on one job); the table of
# docs/results/faults.md is written from its folder by tools/fault_table.py.
faults: $(STAMP)
	CI=true $(BIN)/rover-bench run --suite faults --jobs 1 --out out/suites/faults

# Every decoder and deframer fuzzed (tools/fuzzing/targets.py), FUZZ_INPUTS seeded inputs each on FUZZ_JOBS
# processes: JSON of the inputs, unexpected exceptions, hangs and time per decoder (also out/fuzz/report.json,
# each finding's input in hex beside it); exit 1 on any finding. docs/results/fuzz.md has the figures.
FUZZ_INPUTS ?= 100000
FUZZ_JOBS ?= 2
fuzz: $(STAMP)
	$(BIN)/python tools/fuzz.py --inputs $(FUZZ_INPUTS) --jobs $(FUZZ_JOBS) --out out/fuzz

bench: $(STAMP)
	@for b in benchmarks/*/bench_*.py; do echo "== $$b"; $(BIN)/python $$b; done

# One hour of HIL drive at real time: RSS, descriptors and threads of the bench and the onboard every
# minute as JSON lines (also in out/soak/soak.jsonl); exit 1 if a figure grows by more than 5 % after the first
# 5 minutes (the median of the last third of the samples against that of the first: a lasting growth, not a spike),
# or if the bench's peak after the drive (judging, truth.npz, report.html) passes twice its median while driving.
soak: $(STAMP)
	QT_QPA_PLATFORM=offscreen $(BIN)/python tools/soak.py --out out/soak --duration-s 3600 --interval-s 60 \
		--warmup-s 300

# The documentation site, offline and strict (a broken link or reference fails), into site/.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) out build *.egg-info
