# Set-up and checks. `make demo` and `make test` are the two commands of the README: each
# creates the virtual environment, builds and installs the native wheel, then runs.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: demo test setup lint rust-test py-test bench train

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Builds the wheel from the Rust crates through maturin (pyproject.toml) and installs it
# with the test tools; cargo's incremental build keeps re-runs short. The checks also install
# the cluster extra (Ray, Optuna): the suite runs distributed evaluations and the sweep
# machinery on a local Ray. The demo needs neither.
EXTRAS ?= test
setup: $(PY)
	$(PY) -m pip install --quiet ".[$(EXTRAS)]"

test lint py-test: EXTRAS = test,cluster

# The main job: the bundled policy (policies/td3_grasp) on the 24 held-out built-in objects,
# lift-verified, native inference (no torch); HTML report and JSON summary in reports/.
demo: setup
	$(VENV)/bin/trigrasp evaluate policies/td3_grasp/actor.npz --episodes 2 --out reports/td3_grasp

lint: setup
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --release --workspace --no-deps
	$(VENV)/bin/ruff check python tests benches
	$(VENV)/bin/ruff format --check python tests benches
	$(VENV)/bin/mypy python/trigrasp

# Release mode: the kinematics tests scan millions of arm angles, and the wheel build above
# already compiled the dependencies with this profile.
rust-test:
	cargo test --release -p grasp-core -p grasp-tools -p grasp-fuzz-checks -p grasp-gripper-server

py-test: setup
	$(PY) -m pytest

test: lint rust-test py-test

# The criterion benches live with the tooling they time.
bench:
	cargo bench -p grasp-tools

# Training needs the train extra (torch, SB3, TensorBoard, tqdm, rich, matplotlib).
train: setup
	$(PY) -m pip install --quiet ".[train]"
	$(VENV)/bin/trigrasp train policies/td3_grasp/config.toml
