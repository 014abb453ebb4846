#!/usr/bin/env bash
# Runs a MuJoCo scenario headless and writes its report:
#   scripts/run-sim.sh                      the default scenario, lockstep (as fast as it computes)
#   scripts/run-sim.sh --realtime           the same at wall-clock speed
#   scripts/run-sim.sh --scenario NAME|FILE another timed list of operator commands: a file, or
#                                           the name of one in controller/scenarios/ (e.g.
#                                           manipulation: controller/scenarios/manipulation.toml)
#   scripts/run-sim.sh --profile ideal      perfect sensors and actuators (default: realistic,
#                                           the real robot's sensor and actuator models)
#   scripts/run-sim.sh --seed N             the realistic profile's randomisation (default 1)
#   scripts/run-sim.sh --scene cube         a cube on a table in front of the robot (default:
#                                           the scenario's `scene`, else flat, the floor only)
#   scripts/run-sim.sh --snapshot-at T      a picture of the robot at T s into DIR/snapshot.png
#                                           (default: the scenario's `snapshot_at`, else none)
#   scripts/run-sim.sh --out DIR            where to write (default: target/run-sim/<date-time>)
#   scripts/run-sim.sh --video-fps N        the video's frame rate (default 30)
#   scripts/run-sim.sh --video-size WxH     its frame size (default 640x360)
#   scripts/run-sim.sh --video-from T --video-to T
#                                           only that part of the run, s of sim time (default:
#                                           all of it)
#   scripts/run-sim.sh --no-video           no video
# Sets up and builds what is missing first. Writes DIR/run.lcmlog (every message of the run, in
# the official LCM log format: lcm-logplayer and lcm-spy read it), DIR/summary.md and
# DIR/summary.json (the metrics), the plots DIR/*.png, and DIR/video.mp4 (rendered from the log
# by locoman-replay: a camera following the trunk, sim time and controller mode overlaid; its
# frames' times and the trunk's pixel in DIR/video.json).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

pacing=--lockstep
scenario=controller/scenarios/default.toml
config=controller/config/sim.toml
profile=realistic
seed=1
scene=""
snapshot_at=""
out=""
video=1
video_args=()
while [ "$#" -gt 0 ]; do
  case "$1" in
    --realtime) pacing=--realtime ;;
    --lockstep) pacing=--lockstep ;;
    --scenario) scenario="$2"; shift ;;
    --config) config="$2"; shift ;;
    --profile) profile="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    --scene) scene="$2"; shift ;;
    --snapshot-at) snapshot_at="$2"; shift ;;
    --out) out="$2"; shift ;;
    --video-fps) video_args+=(--fps "$2"); shift ;;
    --video-size) video_args+=(--size "$2"); shift ;;
    --video-from) video_args+=(--from "$2"); shift ;;
    --video-to) video_args+=(--to "$2"); shift ;;
    --no-video) video=0 ;;
    -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
    *) echo "run-sim: unknown argument $1 (try --help)" >&2; exit 2 ;;
  esac
  shift
done
# A name without a path is one of the shipped scenarios.
if [ ! -f "$scenario" ] && [[ "$scenario" != */* ]] && [ -f "controller/scenarios/${scenario%.toml}.toml" ]; then
  scenario="controller/scenarios/${scenario%.toml}.toml"
fi
[ -f "$scenario" ] || { echo "run-sim: no scenario file $scenario (nor controller/scenarios/$scenario.toml)" >&2; exit 2; }
# top_key KEY: the value of a top-level KEY of the scenario (before its first [[step]]), quotes
# and comments stripped; empty if it has none.
top_key() {
  awk -v key="$1" '
    /^[[:space:]]*\[/ { exit }
    $0 ~ "^[[:space:]]*" key "[[:space:]]*=" {
      sub(/^[^=]*=[[:space:]]*/, ""); sub(/[[:space:]]*#.*$/, ""); gsub(/"/, ""); print; exit
    }' "$scenario"
}
# The scenario's scene and picture time, unless the command line says otherwise.
scene="${scene:-$(top_key scene)}"
scene="${scene:-flat}"
snapshot_at="${snapshot_at:-$(top_key snapshot_at)}"
[ -z "$snapshot_at" ] || [[ "$snapshot_at" =~ ^[0-9]+(\.[0-9]+)?$ ]] || { echo "run-sim: --snapshot-at is a time in seconds, not $snapshot_at" >&2; exit 2; }
[ -f "$config" ] || { echo "run-sim: no configuration file $config" >&2; exit 2; }
case "$profile" in ideal|realistic) ;; *) echo "run-sim: --profile is ideal or realistic, not $profile" >&2; exit 2 ;; esac
[[ "$seed" =~ ^[0-9]+$ ]] || { echo "run-sim: --seed is a whole number, not $seed" >&2; exit 2; }
case "$scene" in flat|cube) ;; *) echo "run-sim: --scene is flat or cube, not $scene" >&2; exit 2 ;; esac

scripts/setup.sh
echo "[run-sim] building (release)"
cargo build --release --quiet -p locoman-sim -p locoman-controller -p locoman-report

out="${out:-target/run-sim/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$out"
# The scenario's last step plus two seconds to show where it ends.
duration=$(awk -F= '/^[[:space:]]*at[[:space:]]*=/ { gsub(/[[:space:]]/, "", $2); t = $2 } END { print t + 2 }' "$scenario")
echo "[run-sim] scenario $scenario ($duration s simulated, ${pacing#--}, sim profile $profile, seed $seed, scene $scene${snapshot_at:+, snapshot at $snapshot_at s}); output in $out"

export RUN_OUT="$out" RUN_PACING="$pacing" RUN_SCENARIO="$scenario" RUN_CONFIG="$config" RUN_DURATION="$duration"
export RUN_PROFILE="$profile" RUN_SEED="$seed" RUN_SCENE="$scene" RUN_SNAPSHOT_AT="$snapshot_at"
start=$(date +%s%N)
# Inside: the logger and the controller in the background, the simulation in the foreground;
# then the controller (SIGTERM) and the logger (SIGINT) are stopped, in that order so that the
# log holds the controller's last messages. Each one's exit status is checked. The controller's
# --progress lines and the simulation's summary come to this terminal (stdout); their logs
# (stderr) go to controller.log and sim.log.
scripts/netns.sh bash -c '
  set -euo pipefail
  url="udpm://239.255.76.67:7667?ttl=0"
  # The logger binary itself (the .venv/bin wrapper would not pass the stop signal on), with a
  # 4 MiB socket receive buffer (the default ~200 kB overflows in a lockstep burst and drops
  # messages; the kernel caps it at net.core.rmem_max, and the report counts any gap).
  logger_bin=$(ls .venv/lib/python3*/site-packages/bin/lcm-logger | head -1)
  "$logger_bin" --lcm-url="$url&recv_buf_size=4194304" --quiet --force "$RUN_OUT/run.lcmlog" &
  logger=$!
  target/release/locoman-controller --lcm-url "$url" --config "$RUN_CONFIG" --scenario "$RUN_SCENARIO" \
    --progress 2> "$RUN_OUT/controller.log" &
  controller=$!
  sleep 0.5
  sim=0
  picture=()
  [ -z "$RUN_SNAPSHOT_AT" ] || picture=(--snapshot-at "$RUN_SNAPSHOT_AT" "$RUN_OUT/snapshot.png")
  target/release/locoman-sim "$RUN_PACING" --duration "$RUN_DURATION" --lcm-url "$url" \
    --profile "$RUN_PROFILE" --seed "$RUN_SEED" --scene "$RUN_SCENE" "${picture[@]}" \
    2> "$RUN_OUT/sim.log" || sim=$?
  # stop PID SIGNAL: sends the signal (the process may have ended already) and returns its
  # exit status.
  stop() {
    if kill -0 "$1" 2>/dev/null; then kill "-$2" "$1"; fi
    local rc=0
    wait "$1" || rc=$?
    return "$rc"
  }
  controller_rc=0; stop "$controller" TERM || controller_rc=$?
  logger_rc=0; stop "$logger" INT || logger_rc=$?
  failed=0
  for p in "locoman-sim:$sim:sim.log" "locoman-controller:$controller_rc:controller.log" "lcm-logger:$logger_rc:"; do
    IFS=: read -r name rc log <<< "$p"
    if [ "$rc" -ne 0 ]; then
      failed=1
      echo "[run-sim] $name failed (exit status $rc)${log:+; the end of $RUN_OUT/$log:}" >&2
      [ -z "$log" ] || tail -n 20 "$RUN_OUT/$log" >&2
    fi
  done
  [ "$failed" -eq 0 ]
'
# Each log holds the diagnostics of its process, as plain text (no colour codes off a terminal).
for log in controller.log sim.log; do
  [ -s "$out/$log" ] || { echo "[run-sim] $out/$log is empty" >&2; exit 1; }
  if grep -q $'\e' "$out/$log"; then echo "[run-sim] $out/$log holds terminal escape codes" >&2; exit 1; fi
done
wall_ms=$(( ($(date +%s%N) - start) / 1000000 ))
echo "[run-sim] simulated $duration s in $((wall_ms / 1000)).$(printf %03d $((wall_ms % 1000))) s of wall time"
target/release/locoman-report "$out/run.lcmlog" --out "$out" --title "$(basename "$scenario" .toml)"
made="summary.md, *.png, run.lcmlog${snapshot_at:+, snapshot.png}"
if [ "$video" = 1 ]; then
  video_start=$(date +%s%N)
  target/release/locoman-replay "$out/run.lcmlog" --out "$out/video.mp4" "${video_args[@]}"
  video_ms=$(( ($(date +%s%N) - video_start) / 1000000 ))
  echo "[run-sim] the video took $((video_ms / 1000)).$(printf %03d $((video_ms % 1000))) s of wall time (the run $((wall_ms / 1000)).$(printf %03d $((wall_ms % 1000))) s)"
  made="$made, video.mp4"
fi
echo "[run-sim] done: $out ($made)"
