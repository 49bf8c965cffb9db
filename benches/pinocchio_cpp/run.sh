#!/usr/bin/env bash
# Benchmarks Pinocchio (C++, -O3 -march=native) on the paper arm and spatial7, and optionally
# bracing's criterion benchmarks right after, then prints both side by side.
#
#   benches/pinocchio_cpp/run.sh [--rust] [--rust-native] [--seconds S]
#
#   --rust        also run `cargo bench --bench dynamics` and the paper arm's evaluations of
#                 `cargo bench --bench system` right after (same session, same machine), with
#                 criterion's output in target/pinocchio_cpp/criterion
#   --rust-native also run it built with RUSTFLAGS="-C target-cpu=native" (like Pinocchio's
#                 -march=native), in its own target dir target/native (a full build the
#                 first time), with criterion's output in target/pinocchio_cpp/criterion-native
#   --seconds S   measurement time per Pinocchio benchmark (default 1)
#
# Uses Pinocchio's headers from the pip package `pin` in the project's venv (.venv or
# $BRACING_VENV, as made by test.sh) and installs cmeel-eigen there if Eigen's headers are
# missing. Builds into target/pinocchio_cpp/. Not part of test.sh or CI.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
venv=${BRACING_VENV:-$root/.venv}
out=$root/target/pinocchio_cpp
rust=0
native=0
seconds=1
while [ $# -gt 0 ]; do
  case $1 in
    --rust) rust=1 ;;
    --rust-native) native=1 ;;
    --seconds) seconds=$2; shift ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
  shift
done

py=$venv/bin/python
[ -x "$py" ] || { echo "no venv at $venv: run ./test.sh once (or set BRACING_VENV)" >&2; exit 1; }
prefix=$("$py" -c 'import os, sysconfig; print(os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix"))')
[ -f "$prefix/include/pinocchio/config.hpp" ] ||
  { echo "Pinocchio headers not found under $prefix (pip install pin into $venv)" >&2; exit 1; }
if [ ! -f "$prefix/include/eigen3/Eigen/Core" ]; then
  echo "=== installing cmeel-eigen into $venv (Eigen headers)"
  "$py" -m pip install -q cmeel-eigen
fi

mkdir -p "$out"
for arm in paper_arm spatial7; do
  "$py" "$here/export_model.py" "$root/models/$arm.toml" \
    "$root/tests/fixtures/pinocchio_$arm.json" >"$out/$arm.txt"
done
# The Franka Panda of the installed example-robot-data, through bracing's URDF import (checked
# against Pinocchio's own parser in tests/pinocchio.rs): 7 joints, the fingers locked, "hand" at
# the TCP. Needs the bracing package in the venv (./test.sh installs it).
"$py" - "$out/panda.toml" <<'PY'
import importlib.metadata, pathlib, sys, tempfile
import bracing
dist = importlib.metadata.distribution("example-robot-data")
urdf = dist.locate_file("cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf")
overlay = pathlib.Path(tempfile.mkdtemp()) / "panda.overlay.toml"
overlay.write_text('lock = ["panda_finger_joint1", "panda_finger_joint2"]\n'
                   '[[points]]\nname = "hand"\nlink = "panda_hand_tcp"\nposition = [0.0, 0.0, 0.0]\n')
bracing.Model.from_urdf(urdf, overlay).save(sys.argv[1])
PY
"$py" "$here/export_model.py" "$out/panda.toml" >"$out/panda.txt"
export BRACING_PANDA_MODEL="$out/panda.toml"

# Header-only build: without PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION every algorithm is
# instantiated here, with -march=native, instead of calling the generic x86-64 instances in
# libpinocchio_default.so. The BOOST_* definitions are those pinocchio's CMake config exports
# (lib/cmake/pinocchio/pinocchioTargets.cmake, INTERFACE_COMPILE_DEFINITIONS).
if [ ! -x "$out/bench" ] || [ "$here/bench.cpp" -nt "$out/bench" ] || [ "$0" -nt "$out/bench" ]; then
  echo "=== compiling bench.cpp (g++ -O3 -march=native, about a minute)"
  ${CXX:-g++} -std=c++17 -O3 -march=native -DNDEBUG -Wno-stringop-overread \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
    -isystem "$prefix/include" -isystem "$prefix/include/eigen3" \
    "$here/bench.cpp" -o "$out/bench"
fi

native_bench() {
  (cd "$root" && CARGO_TARGET_DIR="$root/target/native" RUSTFLAGS="-C target-cpu=native" \
    CRITERION_HOME="$out/criterion-native" cargo bench --bench dynamics "$@")
}
# Build first, so that the measurements below follow each other closely.
if [ "$rust" = 1 ]; then
  echo "=== building the criterion benchmarks"
  (cd "$root" && cargo bench --bench dynamics --no-run && cargo bench --bench system --no-run)
fi
if [ "$native" = 1 ]; then
  echo "=== building the criterion benchmarks with -C target-cpu=native"
  native_bench --no-run
fi

echo "=== machine: $(nproc) cores, $(uptime | sed 's/.*load/load/')"
echo "=== Pinocchio (C++)"
"$out/bench" --seconds "$seconds" \
  "paper_arm=$out/paper_arm.txt" "paper_arm:aligned=$out/paper_arm.txt" \
  "spatial7=$out/spatial7.txt" "panda=$out/panda.txt" "panda:aligned=$out/panda.txt" | tee "$out/pinocchio.txt"

if [ "$rust" = 1 ]; then
  echo "=== bracing (cargo bench --bench dynamics), $(uptime | sed 's/.*load/load/')"
  # Criterion's results go to target/pinocchio_cpp/criterion, apart from other runs'.
  (cd "$root" && CRITERION_HOME="$out/criterion" cargo bench --bench dynamics)
  # prepare + solve of the paper arm, next to bench.cpp's constrained_eval.
  (cd "$root" && CRITERION_HOME="$out/criterion" cargo bench --bench system -- paper_arm_p1_voltage)
fi
if [ "$native" = 1 ]; then
  echo "=== bracing, -C target-cpu=native, $(uptime | sed 's/.*load/load/')"
  native_bench
fi
echo "=== after: $(uptime | sed 's/.*load/load/')"
"$py" "$here/table.py" "$out/pinocchio.txt" "$out/criterion" "$out/criterion-native"
