#!/usr/bin/env bash
# Starts the official lcm-spy with the LocoMan message types on its class path, so it decodes
# every LOCOMAN_* channel. See --help.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  cat <<EOF
Usage: scripts/spy.sh [options] [-- lcm-spy arguments...]

Builds build/spy/locoman-types.jar (Java classes for lcm-types/lcm/*.lcm, generated with the
official lcm-gen -j of the lcm wheel in .venv and compiled with javac against its lcm.jar), then
starts that wheel's lcm-spy with lcm.jar and the types jar on CLASSPATH.

The jar is rebuilt only when it is missing, when a .lcm file is newer than it, or when the set of
.lcm files changed (e.g. --with-test-types was added or dropped). scripts/setup.sh is run first
if .venv does not exist yet.

Options:
  --lcm-url URL, --lcm-url=URL
                      LCM URL to listen on, passed to lcm-spy as --lcm-url=URL.
                      Default: \$LCM_DEFAULT_URL if set, else udpm://239.255.76.67:7667?ttl=0
                      (currently: ${default_url}).
  --with-test-types   Also include the torture test types of tests/lcm/*.lcm
                      (packages torture, torture_other).
  --build-only        Build the jar (if needed) and print its path; do not start lcm-spy.
  -h, --help          Show this help.
  --                  Pass the remaining arguments to lcm-spy unchanged.

Environment:
  LCM_DEFAULT_URL     Default LCM URL (see --lcm-url).
  CLASSPATH           Kept, after lcm.jar and the types jar.
  LCM_JVM_OPT         JVM options for lcm-spy (its launcher's default: -Xmx128m -Xms64m).
EOF
}

default_url="${LCM_DEFAULT_URL:-udpm://239.255.76.67:7667?ttl=0}"
lcm_url="$default_url"
build_only=0
with_test_types=0
spy_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --lcm-url)
      [ $# -ge 2 ] || { echo "spy.sh: --lcm-url needs a URL" >&2; exit 2; }
      lcm_url="$2"; shift ;;
    --lcm-url=*) lcm_url="${1#--lcm-url=}" ;;
    --with-test-types) with_test_types=1 ;;
    --build-only) build_only=1 ;;
    --) shift; spy_args=("$@"); break ;;
    *) echo "spy.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[ -n "$lcm_url" ] || { echo "spy.sh: empty LCM URL" >&2; exit 2; }

# --- the official LCM toolchain in .venv -------------------------------------------------------
[ -x "$root/.venv/bin/python" ] || "$root/scripts/setup.sh" >&2
# The lcm wheel installs a whole prefix into site-packages (as tests/src/lib.rs Env::get finds it).
prefix="$("$root/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
lcm_gen="$prefix/bin/lcm-gen"
lcm_spy="$prefix/bin/lcm-spy"
lcm_jar="$prefix/share/java/lcm.jar"
for f in "$lcm_gen" "$lcm_spy" "$lcm_jar"; do
  [ -e "$f" ] || { echo "spy.sh: $f not found: run scripts/setup.sh" >&2; exit 1; }
done
for tool in javac jar java; do
  command -v "$tool" >/dev/null 2>&1 || { echo "spy.sh: $tool not found: install a JDK (scripts/setup.sh does)" >&2; exit 1; }
done

# --- build/spy/locoman-types.jar ---------------------------------------------------------------
out="$root/build/spy"
jar_path="$out/locoman-types.jar"
stamp="$out/locoman-types.jar.lcm-files" # the .lcm files the jar was built from
lcm_files=("$root"/lcm-types/lcm/*.lcm)
if [ "$with_test_types" = 1 ]; then lcm_files+=("$root"/tests/lcm/*.lcm); fi
for f in "${lcm_files[@]}"; do
  [ -f "$f" ] || { echo "spy.sh: no .lcm files at $f" >&2; exit 1; }
done

mkdir -p "$out"
# One build at a time (a test and a user may run this concurrently).
if command -v flock >/dev/null 2>&1; then
  exec 9>"$out/.lock"
  flock 9
fi

needs_build=0
if [ ! -f "$jar_path" ] || [ "$(printf '%s\n' "${lcm_files[@]}")" != "$(cat "$stamp" 2>/dev/null)" ]; then
  needs_build=1
else
  for f in "${lcm_files[@]}"; do
    if [ "$f" -nt "$jar_path" ]; then needs_build=1; break; fi
  done
fi

if [ "$needs_build" = 1 ]; then
  echo "spy.sh: building $jar_path from ${#lcm_files[@]} .lcm files" >&2
  rm -rf "$out/java" "$out/classes"
  mkdir -p "$out/java" "$out/classes"
  "$lcm_gen" -j --jpath "$out/java" "${lcm_files[@]}"
  mapfile -t sources < <(find "$out/java" -name '*.java' | sort)
  javac -nowarn -encoding UTF-8 -cp "$lcm_jar" -d "$out/classes" "${sources[@]}"
  jar cf "$jar_path.tmp" -C "$out/classes" .
  mv -f "$jar_path.tmp" "$jar_path"
  printf '%s\n' "${lcm_files[@]}" >"$stamp"
fi

if [ "$build_only" = 1 ]; then
  echo "$jar_path"
  exit 0
fi

# --- lcm-spy ---------------------------------------------------------------------------------
# The wheel's launcher (a sh script) adds lcm.jar and the jchart2d jars, appends $CLASSPATH to
# java's -cp, and execs `java ... lcm.spy.Spy "$@"`; lcm-spy also scans $CLASSPATH for types.
export CLASSPATH="$lcm_jar:$jar_path${CLASSPATH:+:$CLASSPATH}"
exec "$lcm_spy" --lcm-url="$lcm_url" "${spy_args[@]}"
