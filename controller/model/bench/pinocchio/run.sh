#!/usr/bin/env bash
# Times Pinocchio (C++) on the same URDF and states as the Rust dynamics bench, so that
# `cargo bench -p locoman-model --bench dynamics` can print the ratios. Optional; not part of the
# tests or CI. See README.md next to this file.
#
#   cargo bench -p locoman-model --bench dynamics      # writes target/bench/dynamics-states.txt
#   controller/model/bench/pinocchio/run.sh            # writes target/bench/pinocchio.json
#   cargo bench -p locoman-model --bench dynamics      # now with the Pinocchio columns
#
# Environment:
#   PYTHON              interpreter whose site-packages get Pinocchio (default: the repo's .venv)
#   CALLS               timed calls per operation (default 50000, as the Rust bench)
#   PIN_BENCH_PRECOMPILED=1
#                       call the algorithms precompiled in the wheel's libpinocchio_default.so
#                       (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION) instead of compiling them from
#                       the headers with the flags below (the default, same baseline as Rust)
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../../../.." && pwd)"
PYTHON="${PYTHON:-$ROOT/.venv/bin/python}"
CALLS="${CALLS:-50000}"
URDF="$ROOT/robot/description/locoman.urdf"
OUT="$ROOT/target/bench"
STATES="$OUT/dynamics-states.txt"
BIN="$OUT/pinocchio-bench"

if [[ ! -s "$STATES" ]]; then
  echo "run.sh: $STATES is missing." >&2
  echo "Run the Rust bench first, it writes the states this bench times:" >&2
  echo "  cargo bench -p locoman-model --bench dynamics" >&2
  exit 1
fi
if [[ ! -f "$URDF" ]]; then
  echo "run.sh: $URDF is missing" >&2
  exit 1
fi
if [[ ! -x "$PYTHON" ]]; then
  echo "run.sh: no Python at $PYTHON (set PYTHON, or create the repo's .venv with scripts/setup.sh)" >&2
  exit 1
fi
command -v g++ >/dev/null || { echo "run.sh: g++ is needed (apt-get install g++)" >&2; exit 1; }

# --- Pinocchio: the `pin` wheel ships the C++ headers and shared libraries (cmeel layout). ---
if ! "$PYTHON" -c "import pinocchio" 2>/dev/null; then
  echo "== installing Pinocchio (pip install pin)"
  "$PYTHON" -m pip install --quiet pin
fi
# The cmeel prefix: <site-packages>/cmeel.prefix, with include/, lib/, lib/cmake/.
PREFIX="$("$PYTHON" -m cmeel cmake 2>/dev/null | tr ':' '\n' | head -n1 || true)"
if [[ -z "$PREFIX" || ! -d "$PREFIX/include/pinocchio" ]]; then
  PREFIX="$("$PYTHON" -c 'import cmeel, pathlib; print(pathlib.Path(cmeel.__file__).parent.parent / "cmeel.prefix")')"
fi
[[ -f "$PREFIX/include/pinocchio/config.hpp" ]] || {
  echo "run.sh: Pinocchio's C++ headers not found under $PREFIX/include/pinocchio" >&2
  exit 1
}
# Headers the wheels need at build time but do not pull in as run-time dependencies.
if [[ ! -f "$PREFIX/include/eigen3/Eigen/Core" ]]; then
  echo "== installing Eigen headers (pip install cmeel-eigen)"
  "$PYTHON" -m pip install --quiet cmeel-eigen
fi
if [[ ! -f "$PREFIX/include/urdfdom_headers/urdf_model/model.h" ]]; then
  echo "== installing urdfdom headers (pip install cmeel-urdfdom-headers)"
  "$PYTHON" -m pip install --quiet cmeel-urdfdom-headers
fi

# Compile definitions that Pinocchio's CMake targets export (pinocchio_headers: Boost.MPL limits;
# pinocchio_parsers: URDFDOM and its header version), read from its CMake config.
DEFS="$("$PYTHON" - "$PREFIX/lib/cmake/pinocchio/pinocchioTargets.cmake" <<'EOF'
import re, sys
text = open(sys.argv[1]).read()
defs = []
for target in ("pinocchio_headers", "pinocchio_parsers"):
    m = re.search(r"set_target_properties\(pinocchio::%s PROPERTIES(.*?)\n\)" % target, text, re.S)
    d = m and re.search(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', m.group(1))
    if not d:
        sys.exit("no compile definitions for pinocchio::%s in %s" % (target, sys.argv[1]))
    for x in d.group(1).split(";"):
        if x and "$" not in x and x != "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION" and x not in defs:
            defs.append(x)
print(" ".join("-D" + x for x in defs))
EOF
)"
VERSION="$(sed -n 's/^# *define PINOCCHIO_VERSION "\(.*\)"/\1/p' "$PREFIX/include/pinocchio/config.hpp")"

# Same baseline as the Rust build: optimised, plain x86-64 (no -march=native).
OPT=(-O3 -march=x86-64 -DNDEBUG)
MODE="header-only (algorithms compiled here)"
if [[ "${PIN_BENCH_PRECOMPILED:-0}" == 1 ]]; then
  OPT+=(-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
  MODE="precompiled (algorithms from libpinocchio_default.so)"
fi
# shellcheck disable=SC2206,SC2054  # $DEFS splits on purpose; -Wl,-rpath,DIR has commas on purpose
CMD=(g++ -std=c++17 "${OPT[@]}" $DEFS
  "-DPIN_BENCH_CXXFLAGS=\"${OPT[*]}\""
  -I"$PREFIX/include" -I"$PREFIX/include/eigen3" -I"$PREFIX/include/urdfdom_headers" -I"$PREFIX/include/urdfdom"
  "$HERE/bench.cpp" -o "$BIN"
  -L"$PREFIX/lib" -Wl,-rpath,"$PREFIX/lib" -lpinocchio_parsers -lpinocchio_default)

mkdir -p "$OUT"
STAMP="$OUT/pinocchio-bench.cmd"
if [[ ! -x "$BIN" || "$HERE/bench.cpp" -nt "$BIN" || "$(cat "$STAMP" 2>/dev/null)" != "${CMD[*]}" ]]; then
  echo "== compiling $BIN against Pinocchio $VERSION in $PREFIX, $MODE (takes a minute)"
  echo "${CMD[*]}"
  rm -f "$STAMP"
  "${CMD[@]}"
  echo "${CMD[*]}" >"$STAMP"
fi

echo "== running ($CALLS calls per operation)"
"$BIN" "$URDF" "$STATES" "$OUT" "$CALLS"
echo "Now run \`cargo bench -p locoman-model --bench dynamics\` again to see the ratios."
