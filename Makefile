# One place for the commands that developers and CI both run (.ci/run calls `make ci`).
# `make demo` installs everything into .venv and runs the paper's scenario end to end;
# `make test` runs every Rust and Python test; `make test-pythons` the Python suite again on the
# oldest and newest supported Python (CI: `make ci`).

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# The fewest tests each runner must execute: a run that collects fewer fails (never passes silently).
# Kept at ≥ 95 % of the real counts (198 Rust, 716 Python when set): after adding or removing tests,
# read the counts `make test` prints ("cargo test: N tests passed", "pytest: N tests passed") and set
# each minimum to ceil(0.95 × N). A skipped or ignored test fails unless tests/allowed_skips.txt
# lists it with its reason.
MIN_RUST_TESTS   ?= 189
MIN_PYTHON_TESTS ?= 681
# The oldest and newest Python of requires-python (pyproject.toml), found on PATH or in pyenv.
TEST_PYTHONS ?= 3.10 3.13

.PHONY: help install build demo test test-rust test-python test-pythons wheel lint fmt nostd stubtest bench \
	bench-python accuracy ci clean

help:
	@echo "make demo      install into $(VENV) and run 'astrosins demo'"
	@echo "make test      every Rust and Python test"
	@echo "make test-pythons  the Python suite on Python $(TEST_PYTHONS) from one abi3 wheel"
	@echo "make lint      cargo fmt --check, clippy -D warnings, ruff, mypy, stubtest, no_std build"
	@echo "make bench     criterion benchmarks of the Rust stages (make bench-python: Python side by side)"
	@echo "make accuracy  regenerate the accuracy tables of docs/ (several seeds and parameter sets)"

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

# Installs the package (release build of the native module) and its dev tools.
install: $(BIN)/activate
	$(BIN)/pip install -e ".[dev]"

# Rebuilds the native module in place after a Rust change.
build: $(BIN)/activate
	$(BIN)/maturin develop --release

demo: install
	$(BIN)/astrosins demo --out astrosins-demo

test: test-rust test-python

test-rust:
	MIN_TESTS=$(MIN_RUST_TESTS) scripts/cargo-test-counted.sh --workspace

test-python: $(BIN)/activate
	@test -x $(BIN)/astrosins || $(MAKE) install
	$(BIN)/python scripts/pytest-counted.py $(MIN_PYTHON_TESTS) tests

# The native module is abi3 (one build for every Python ≥ 3.10): one wheel, a venv per interpreter
# (.venv-pyX.Y) with the wheel and the `test` extra, the same counted suite in each.
wheel: $(BIN)/activate
	rm -rf dist
	$(BIN)/maturin build --release --out dist

test-pythons: wheel
	@for v in $(TEST_PYTHONS); do $(MAKE) --no-print-directory test-python-$$v || exit 1; done

test-python-%:
	@py=$$(scripts/find-python.sh $*) || exit 1; \
	echo "== Python $* ($$py)"; \
	$$py -m venv --clear $(VENV)-py$* && \
	$(VENV)-py$*/bin/pip install --quiet --disable-pip-version-check "$$(ls dist/astrosins-*.whl)[test]" && \
	$(VENV)-py$*/bin/python scripts/pytest-counted.py $(MIN_PYTHON_TESTS) tests -q

lint: nostd
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(BIN)/ruff check python tests scripts benches
	$(BIN)/ruff format --check python tests scripts benches
	$(BIN)/mypy
	$(MAKE) stubtest

fmt:
	cargo fmt --all
	$(BIN)/ruff format python tests scripts benches
	$(BIN)/ruff check --fix python tests scripts benches

# The core must build without std and without an allocator: `#![no_std]` and no `alloc`.
nostd:
	cargo build -p astrosins-core --no-default-features
	@! grep -rnE 'extern crate (std|alloc)|use (std|alloc)::' crates/astrosins-core/src \
		|| (echo "astrosins-core must not use std or alloc" && false)

stubtest: $(BIN)/activate
	$(BIN)/python -m mypy.stubtest astrosins._native --allowlist scripts/stubtest-allowlist.txt

bench:
	cargo bench --workspace

# Python side-by-side benchmarks (both sides in one process, ratios printed).
bench-python: $(BIN)/activate
	$(BIN)/python benches/bench_attitude.py
	$(BIN)/python benches/bench_sins.py
	$(BIN)/python benches/bench_baselines.py

# Every accuracy table of docs/ (several seeds, parameter sets other than the paper's); minutes.
accuracy: $(BIN)/activate
	$(BIN)/python scripts/accuracy_table.py --runs 50 --out docs/ACCURACY.md
	$(BIN)/python scripts/accuracy_sins.py --out docs/accuracy-sins.md --sweep-sg
	$(BIN)/python scripts/accuracy_paper.py
	$(BIN)/python scripts/accuracy_baselines.py --out docs/accuracy-baselines.md
	$(BIN)/python scripts/accuracy_calibration.py --out docs/accuracy-calibration.md

ci: install lint test test-pythons

clean:
	cargo clean
	rm -rf $(VENV) $(VENV)-py* dist astrosins-demo
