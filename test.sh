#!/usr/bin/env bash
# Runs every check of the project: formatting, lints, the Rust tests (including the live
# comparison against Pinocchio), the examples, and the Python package's tests.
#
# Creates its own Python venv (.venv, or $BRACING_VENV) and installs what it needs from
# python/requirements-test.txt. Needs cargo and python3 (>= 3.10) on PATH.
set -euo pipefail
cd "$(dirname "$0")"
root=$(pwd)
venv=${BRACING_VENV:-$root/.venv}
step() { printf '\n=== %s\n' "$*"; }

step "python venv ($venv)"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q -r python/requirements-test.txt
export PYO3_PYTHON="$venv/bin/python"
# The Panda scenario reads its URDF from the installed example-robot-data (models/panda.overlay.toml),
# which the Rust side finds by asking this interpreter (bracing::model::robot_data_dir).
export BRACING_PYTHON="$venv/bin/python"

# The 3-D view's test opens its HTML in a real headless browser: Debian's chromium, installed
# only when missing (and only where apt-get can run as root); otherwise that test skips.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 \
    && [ "$(id -u)" = 0 ]; then
    step "apt-get install chromium (headless browser for the 3-D view test)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null \
        || { apt-get update -q >/dev/null && \
             DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null; } \
        || echo "chromium could not be installed: the browser test will skip"
fi

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy (workspace, all targets, -D warnings)"
cargo clippy --workspace --all-targets --release -- -D warnings

step "cargo doc (warnings are errors: broken intra-doc links)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --release -p bracing

step "Pinocchio reference values (live)"
"$venv/bin/python" tests/oracle/pinocchio_dynamics.py target/pinocchio
"$venv/bin/python" tests/oracle/pinocchio_constrained.py target/pinocchio

step "cargo test"
BRACING_PINOCCHIO_DIR="$root/target/pinocchio" cargo test --release

step "examples"
cargo run --release --example paper -- --out target/example-out
cargo run --release --example decoupling
cargo run --release --example approach_brace_release   # (writes out/, ignored by git)
cargo run --release --example panda_brace
cargo run --release --example schema -- target/schema   # (tests/schema.rs compares docs/schema)

# --- Python package (pyproject.toml, python/) ------------------------------------------------
# Builds the extension with maturin (release profile, in the workspace target/ dir, so a rerun
# only rebuilds what changed) and installs it into the venv, then lints, type-checks, checks the
# stubs against the built module, and runs the tests. maturin comes from requirements-test.txt,
# hence --no-build-isolation; numpy is already there, hence --no-deps.
step "python package: build and install"
"$venv/bin/python" -m pip install -q --no-build-isolation --no-deps .
step "python package: generated classes up to date (python/codegen/generate.py --check)"
"$venv/bin/python" python/codegen/generate.py --check
step "python package: ruff, mypy, stubtest"
"$venv/bin/python" -m ruff check python
"$venv/bin/python" -m ruff format --check python
"$venv/bin/python" -m mypy python
"$venv/bin/python" -m mypy.stubtest bracing
# pytest also runs `cargo run --release --example paper` (its summary against the Python run)
# and python/examples/paper_figures.py (figures into a temporary folder, checked non-empty).
step "python package: pytest"
"$venv/bin/python" -m pytest python/tests -q
# --- end of the Python package block ----------------------------------------------------------

echo
echo "all checks passed"
