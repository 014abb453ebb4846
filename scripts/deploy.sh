#!/usr/bin/env bash
# Deploys the LocoMan stack to a robot's onboard PC over ssh, and rolls it back.
#
#   scripts/deploy.sh HOST [--arch x86_64|aarch64] [--package FILE.deb] [--force]
#   scripts/deploy.sh HOST --rollback [--force]
#     common: [--port N] [--identity KEY] [--ssh-option OPT]... [--lcm-url URL] [--no-check]
#
# HOST is what ssh takes (user@host); the remote user is root or has passwordless sudo.
#
# A deploy: finds the target's architecture (dpkg), builds its package (scripts/package.sh)
# unless --package names one, refuses while the robot side is ARMED (a restart damps it and
# the robot sits down: put it down first, or --force), copies the package over, keeps it in
# /var/lib/locoman/releases next to the version it replaces, installs it with dpkg keeping
# every configuration file changed on the robot (the package's own version lands beside it as
# .dpkg-dist, and the deploy says so), restarts the robot side and the controller, and checks
# that they came up: the robot side PASSIVE and unarmed, the controller answering its states
# (locoman-watch on the target). --rollback reinstalls the version the last deploy replaced
# (and the one after it becomes the version to roll back to), restarts and checks the same way.
#
# Services: systemd where the target runs it (locoman-robot.service, locoman-controller.service).
# A target without systemd (a container-like root, as the deploy test uses) gets them started
# with start-stop-daemon, logs in /var/log/locoman/; the deploy says which it used.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
say() { printf '[deploy] %s\n' "$*"; }
die() { printf '[deploy] error: %s\n' "$*" >&2; exit 1; }

usage() { sed -n '2,22p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }

host="" arch="" package="" port="" identity="" rollback=0 force=0 check=1
lcm_url="udpm://239.255.76.67:7667?ttl=0"
ssh_options=(-o BatchMode=yes -o ConnectTimeout=10)
while [ $# -gt 0 ]; do
  case "$1" in
    --arch) arch="${2:?--arch needs x86_64 or aarch64}"; shift 2 ;;
    --package) package="${2:?--package needs a .deb}"; shift 2 ;;
    --port) port="${2:?--port needs a number}"; shift 2 ;;
    --identity) identity="${2:?--identity needs a key file}"; shift 2 ;;
    --ssh-option) ssh_options+=(-o "${2:?--ssh-option needs an option}"); shift 2 ;;
    --lcm-url) lcm_url="${2:?--lcm-url needs a URL}"; shift 2 ;;
    --rollback) rollback=1; shift ;;
    --force) force=1; shift ;;
    --no-check) check=0; shift ;;
    -h|--help) usage; exit 0 ;;
    -*) usage >&2; die "unknown option $1" ;;
    *) [ -z "$host" ] || die "one HOST only (got $host and $1)"; host="$1"; shift ;;
  esac
done
[ -n "$host" ] || { usage >&2; die "no HOST"; }
case "$arch" in ""|x86_64|aarch64) ;; *) die "--arch $arch: x86_64 or aarch64" ;; esac

ssh_cmd=(ssh "${ssh_options[@]}")
scp_cmd=(scp -q "${ssh_options[@]}")
if [ -n "$port" ]; then ssh_cmd+=(-p "$port"); scp_cmd+=(-P "$port"); fi
if [ -n "$identity" ]; then ssh_cmd+=(-i "$identity"); scp_cmd+=(-i "$identity"); fi
remote() { "${ssh_cmd[@]}" "$host" "$@"; }

# The target side, run as root through `bash -s`: one function per action.
read -r -d '' target_side <<'TARGET' || true
set -euo pipefail
say() { printf '[deploy@%s] %s\n' "$(hostname)" "$*"; }
die() { printf '[deploy@%s] error: %s\n' "$(hostname)" "$*" >&2; exit 1; }
releases=/var/lib/locoman/releases
units=(locoman-robot locoman-controller)
systemd() { [ -d /run/systemd/system ] && command -v systemctl >/dev/null 2>&1; }

armed_check() {
  # A robot side that is ARMED holds the robot up: restarting it damps it and it sits down.
  command -v locoman-watch >/dev/null 2>&1 || return 0
  if locoman-watch --lcm-url "$LCM_URL" --seconds 1 --expect armed >/dev/null 2>&1; then
    if [ "$FORCE" = 1 ]; then
      say "the robot side is ARMED; going on (--force): it will damp and the robot sit down"
    else
      die "the robot side is ARMED: a restart damps it and the robot sits down. Put it down (passive) first, or pass --force"
    fi
  fi
}

stop_services() {
  if systemd; then
    systemctl stop "${units[@]}" 2>/dev/null || true
  else
    for u in "${units[@]}"; do
      start-stop-daemon --stop --quiet --oknodo --retry TERM/15/KILL/5 --pidfile "/run/locoman/$u.pid" --remove-pidfile
    done
  fi
}

start_services() {
  if systemd; then
    systemctl daemon-reload
    systemctl restart "${units[@]}"
    say "services restarted by systemd: ${units[*]}"
  else
    mkdir -p /run/locoman /var/log/locoman
    start-stop-daemon --start --background --make-pidfile --pidfile /run/locoman/locoman-robot.pid \
      --output /var/log/locoman/locoman-robot.log \
      --exec /usr/bin/locoman-robot -- --config /etc/locoman/robot.toml --rt-priority 80 --lcm-url "$LCM_URL"
    start-stop-daemon --start --background --make-pidfile --pidfile /run/locoman/locoman-controller.pid \
      --output /var/log/locoman/locoman-controller.log \
      --exec /usr/bin/locoman-controller -- --config /etc/locoman/controller.toml --lcm-url "$LCM_URL"
    say "no systemd on this host: services started with start-stop-daemon, logs in /var/log/locoman/"
  fi
}

show_logs() {
  for u in "${units[@]}"; do
    echo "---- $u"
    if systemd; then journalctl -u "$u" -n 30 --no-pager || true
    else tail -n 30 "/var/log/locoman/$u.log" 2>/dev/null || true; fi
  done
}

check_services() {
  [ "$CHECK" = 1 ] || { say "not checked (--no-check)"; return 0; }
  # The robot side runs its start-up checks first (about 10 ms on the Go1, more with the arms).
  local tries=0
  until out=$(locoman-watch --lcm-url "$LCM_URL" --seconds 2 --expect passive --controller 2>&1); do
    tries=$((tries + 1))
    if [ $tries -ge 5 ]; then
      printf '%s\n' "$out" >&2
      show_logs >&2
      die "the services did not come up (robot side PASSIVE, controller answering); roll back with scripts/deploy.sh HOST --rollback"
    fi
    sleep 1
  done
  printf '%s\n' "$out"
  say "up: robot side PASSIVE and unarmed, the controller answering"
}

install_package() {
  local pkg="$1" mode="${2:-deploy}"
  local version arch name current
  version=$(dpkg-deb -f "$pkg" Version) || die "$pkg is no Debian package"
  arch=$(dpkg-deb -f "$pkg" Architecture)
  [ "$(dpkg-deb -f "$pkg" Package)" = locoman ] || die "$pkg is not the locoman package"
  [ "$arch" = "$(dpkg --print-architecture)" ] || die "$pkg is for $arch, this host is $(dpkg --print-architecture)"
  name="locoman_${version}_${arch}.deb"
  mkdir -p "$releases"
  current=$(dpkg-query -W -f='${Version}' locoman 2>/dev/null || true)
  armed_check
  if [ "$mode" = deploy ]; then
    [ "$pkg" = "$releases/$name" ] || cp "$pkg" "$releases/$name"
    if [ -n "$current" ]; then
      if [ -f "$releases/locoman_${current}_${arch}.deb" ]; then
        echo "locoman_${current}_${arch}.deb" > "$releases/previous"
      else
        say "warning: the installed $current has no saved package here: no rollback to it"
        rm -f "$releases/previous"
      fi
    fi
  fi
  stop_services
  say "installing $version (was ${current:-not installed})"
  # Never overwrite a configuration file changed on the robot (confold), and never ask.
  local out
  out=$(mktemp)
  DEBIAN_FRONTEND=noninteractive dpkg -i --force-confold --force-confdef "$pkg" 2>&1 | tee "$out"
  [ "${PIPESTATUS[0]}" = 0 ] || die "dpkg could not install $pkg"
  echo "$name" > "$releases/current"
  # dpkg names each configuration file it kept; put the package's version beside it (dpkg
  # does so only on upgrades) and say where.
  local kept f
  kept=$(awk "/^Configuration file '/ { f = \$3; gsub(/'/, \"\", f) } /Keeping old config file/ && f { print f; f = \"\" }" "$out")
  rm -f "$out"
  for f in $kept; do
    [ -e "$f.dpkg-dist" ] || dpkg-deb --fsys-tarfile "$pkg" | tar -xO ".$f" > "$f.dpkg-dist" 2>/dev/null || true
    say "kept $f (changed on this robot); the package's version is $f.dpkg-dist — compare: diff $f $f.dpkg-dist"
  done
  # The others that differ from the package's own version, kept without a word from dpkg
  # (the package did not change them): said too, so nobody takes them for the defaults.
  local path sum
  while read -r path sum _; do
    [ -n "$path" ] && [ -f "$path" ] || continue
    case " $kept " in *" $path "*) continue ;; esac
    [ "$(md5sum < "$path" | cut -d' ' -f1)" = "$sum" ] ||
      say "$path differs from the package's version (kept, as changed on this robot)"
  done < <(dpkg-query -W -f='${Conffiles}\n' locoman)
  if [ "$mode" = deploy ]; then
    # Keep the installed release, the one to roll back to, and one more.
    local keep=("$name")
    [ -f "$releases/previous" ] && keep+=("$(cat "$releases/previous")")
    ls -1t "$releases"/locoman_*.deb 2>/dev/null | tail -n +4 | while read -r old; do
      case " ${keep[*]} " in *" $(basename "$old") "*) ;; *) rm -f "$old"; say "removed the old release $(basename "$old")" ;; esac
    done
  fi
  start_services
  check_services
}

case "$1" in
  arch) dpkg --print-architecture ;;
  install) pkg="$2"; install_package "$pkg" deploy; rm -f "$pkg" ;;
  rollback)
    [ -f "$releases/previous" ] || die "no previous release recorded in $releases: nothing to roll back to"
    prev=$(cat "$releases/previous")
    cur=$(cat "$releases/current" 2>/dev/null || true)
    [ -f "$releases/$prev" ] || die "the previous release $releases/$prev is missing"
    say "rolling back to $prev (from ${cur:-unknown})"
    install_package "$releases/$prev" rollback
    # Rolling back again returns to the release just left.
    if [ -n "$cur" ] && [ -f "$releases/$cur" ]; then echo "$cur" > "$releases/previous"; else rm -f "$releases/previous"; fi
    ;;
  *) die "unknown action $1" ;;
esac
TARGET

# Root on the target, directly or through sudo.
sudo_prefix=$(remote 'if [ "$(id -u)" = 0 ]; then echo; else echo "sudo -n"; fi') ||
  die "cannot reach $host over ssh"
on_target() {
  # shellcheck disable=SC2086
  remote env LCM_URL="'$lcm_url'" FORCE=$force CHECK=$check $sudo_prefix bash -s -- "$@" <<<"$target_side"
}

if [ "$rollback" = 1 ]; then
  [ -z "$package" ] || die "--rollback takes no --package"
  on_target rollback
  say "rolled back on $host"
  exit 0
fi

target_arch=$(on_target arch)
case "$target_arch" in
  amd64) want=x86_64 ;;
  arm64) want=aarch64 ;;
  *) die "$host is $target_arch: packages exist for amd64 (x86_64) and arm64 (aarch64)" ;;
esac
[ -z "$arch" ] || [ "$arch" = "$want" ] || die "--arch $arch, but $host is $target_arch ($want)"

if [ -z "$package" ]; then
  say "building the $want package"
  "$root/scripts/package.sh" --arch "$want"
  package=$(ls -1t "$root"/target/deb/locoman_*_"$target_arch".deb 2>/dev/null | head -n 1)
  [ -n "$package" ] || die "scripts/package.sh made no $target_arch package"
fi
[ -f "$package" ] || die "no such package: $package"

# The copy lands as the ssh user's own file; root reads it and removes it after the install.
tmp=$(remote mktemp /tmp/locoman-deploy-XXXXXX.deb)
say "copying $(basename "$package") to $host"
target_path="$host:$tmp"
"${scp_cmd[@]}" "$package" "$target_path"
on_target install "$tmp"
say "deployed $(basename "$package") on $host"
