#!/usr/bin/env bash
# The deployment end to end, without a robot: scripts/deploy.sh against a target that is this
# machine seen through a copy-on-write overlay (a container-like root: the real system is
# never written), reached over ssh (an sshd inside that root) in a private network namespace,
# with the hardware emulator standing in for the robot.
#
#   scripts/test-deploy.sh [--package FILE.deb | --profile test]
#     root; default: the release package of scripts/package.sh --arch x86_64; --profile test
#     packages the test build instead (scripts/test.sh runs it so, after its tests)
#
# What it checks: a first deploy installs, keeps the robot's own configuration (the emulator's
# robot.toml, placed there before, as a robot owner's would be) and says so, starts the robot
# side and the controller and finds them up (PASSIVE, answering); a second version deploys over
# it with a configuration file changed on the target kept and reported; --rollback brings the
# first version back, up and checked; a second --rollback returns to the second; with the robot
# stood up by the controller (ARMED) a deploy is refused and changes nothing. Every step's
# output is in $work/log.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
say() { printf '[test-deploy] %s\n' "$*"; }
fail() { printf '[test-deploy] FAILED: %s\n' "$*" >&2; exit 1; }

package="" profile=release
while [ $# -gt 0 ]; do
  case "$1" in
    --package) package="$2"; shift 2 ;;
    --profile) profile="$2"; shift 2 ;;
    --inside) shift; break ;;
    *) echo "usage: scripts/test-deploy.sh [--package FILE.deb | --profile test]" >&2; exit 2 ;;
  esac
done

if [ "${LOCOMAN_DEPLOY_INSIDE:-0}" != 1 ]; then
  # --- outside: set-up, then the same script again inside new mount and network namespaces.
  if [ "$(id -u)" != 0 ]; then
    echo "SKIPPED deploy test: needs root (overlay mounts, an sshd, namespaces); run it as root"
    exit 0
  fi
  if ! grep -qw overlay /proc/filesystems && ! modprobe overlay 2>/dev/null; then
    echo "SKIPPED deploy test: this kernel has no overlay filesystem"
    exit 0
  fi
  missing=()
  for p in openssh-server openssh-client; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ "${#missing[@]}" -gt 0 ]; then
    say "installing ${missing[*]}"
    # No service starts: there is no init here to start it, and the test runs its own sshd.
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
  fi
  if [ -z "$package" ]; then
    "$root/scripts/package.sh" --arch x86_64 --profile "$profile"
    out=deb
    [ "$profile" = release ] || out=deb-test
    package=$(ls -1t "$root"/target/$out/locoman_*_amd64.deb | head -n 1)
  fi
  [ -f "$package" ] || fail "no package $package"
  package="$(cd "$(dirname "$package")" && pwd)/$(basename "$package")"
  # The emulator of the test build (a no-op after scripts/test.sh, which runs this test after
  # its own).
  (cd "$root" && cargo test --workspace --no-run --locked --quiet)
  export LOCOMAN_DEPLOY_INSIDE=1 LOCOMAN_DEPLOY_PACKAGE="$package"
  exec unshare -mn --propagation private "${BASH_SOURCE[0]}" --inside
fi

# --- inside the namespaces
work=$(mktemp -d /tmp/locoman-deploy-test.XXXXXX)
log="$work/log"
: >"$log"
target="$work/merged"
mkdir -p "$work/upper" "$work/work" "$target"
pids=()
cleanup() {
  local rc=$?
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  # The services started inside the target.
  for f in "$target"/run/locoman/*.pid; do [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true; done
  wait 2>/dev/null || true
  if [ $rc -ne 0 ]; then echo "---- log ($log)" >&2; tail -n 80 "$log" >&2; fi
  exit $rc
}
trap cleanup EXIT

ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo

# The target: this machine's root, writes going to $work/upper only.
mount -t overlay overlay -o "lowerdir=/,upperdir=$work/upper,workdir=$work/work" "$target"
mount -t proc proc "$target/proc"
mount --rbind /dev "$target/dev"
mount --rbind /sys "$target/sys"
mount -t tmpfs tmpfs "$target/run"
mount -t tmpfs tmpfs "$target/tmp"
# A clean slate for the package in the target (the host may have none anyway).
rm -rf "$target/etc/locoman" "$target/var/lib/locoman"
chroot "$target" sh -c 'dpkg -r locoman >/dev/null 2>&1 || true'

# ssh into it: host key and client key made here.
mkdir -p "$work/ssh"
ssh-keygen -q -t ed25519 -N '' -f "$work/ssh/host" >/dev/null
ssh-keygen -q -t ed25519 -N '' -f "$work/ssh/client" >/dev/null
mkdir -p "$target/run/sshd" "$target/root/.ssh"
cp "$work/ssh/host" "$target/run/host_key"
cp "$work/ssh/client.pub" "$target/root/.ssh/authorized_keys"
chmod 600 "$target/run/host_key" "$target/root/.ssh/authorized_keys"
chroot "$target" /usr/sbin/sshd -D -e -p 2222 -o ListenAddress=127.0.0.1 -h /run/host_key \
  -o PermitRootLogin=prohibit-password -o PasswordAuthentication=no -o UsePAM=no \
  -o StrictModes=no >>"$log" 2>&1 &
pids+=($!)

# The robot: the emulator, its servo bus linked where the target's robot.toml looks.
"$root/target/debug/locoman-emulator" --go1-bind 127.0.0.1:8007 --serial-link "$target/run/locoman-serial" \
  --pose lying >>"$log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -e "$target/run/locoman-serial" ] && break; sleep 0.1; done
[ -e "$target/run/locoman-serial" ] || fail "the emulator made no serial link"
# The robot owner's configuration, there before the first install.
mkdir -p "$target/etc/locoman"
sed -e 's|/tmp/locoman-emulator-serial|/run/locoman-serial|' "$root/robot/config/emulator.toml" \
  >"$target/etc/locoman/robot.toml"
# The emulator's clock is lockstep with the controller: realtime pacing for services.
grep -q 'kind = "lockstep"' "$target/etc/locoman/robot.toml" || fail "emulator.toml changed: no lockstep clock"

deploy=("$root/scripts/deploy.sh" root@127.0.0.1 --port 2222 --identity "$work/ssh/client"
  --ssh-option StrictHostKeyChecking=no --ssh-option "UserKnownHostsFile=$work/ssh/known_hosts")
for _ in $(seq 50); do
  ssh -q -o BatchMode=yes -o StrictHostKeyChecking=no -o "UserKnownHostsFile=$work/ssh/known_hosts" \
    -p 2222 -i "$work/ssh/client" root@127.0.0.1 true 2>/dev/null && break
  sleep 0.1
done

step() { say "$1"; echo "==== $1" >>"$log"; }
installed() { chroot "$target" dpkg-query -W -f='${Version}' locoman; }

# A second version of the same package, for the upgrade and the rollback.
v1=$(dpkg-deb -f "$LOCOMAN_DEPLOY_PACKAGE" Version)
v2="$v1+redeploy1"
dpkg-deb -R "$LOCOMAN_DEPLOY_PACKAGE" "$work/v2"
sed -i "s/^Version: .*/Version: $v2/" "$work/v2/DEBIAN/control"
dpkg-deb --root-owner-group -b "$work/v2" "$work/locoman_${v2}_amd64.deb" >/dev/null

step "deploy $v1 (first install)"
out=$("${deploy[@]}" --package "$LOCOMAN_DEPLOY_PACKAGE" 2>&1 | tee -a "$log") || fail "first deploy"
[ "$(installed)" = "$v1" ] || fail "installed $(installed), not $v1"
grep -q "kept /etc/locoman/robot.toml" <<<"$out" || fail "the kept robot.toml was not reported"
grep -q "/run/locoman-serial" "$target/etc/locoman/robot.toml" || fail "robot.toml was overwritten"
[ -f "$target/etc/locoman/robot.toml.dpkg-dist" ] || fail "no robot.toml.dpkg-dist"
grep -q "up: robot side PASSIVE and unarmed, the controller answering" <<<"$out" || fail "not checked up"

step "deploy $v2 over it, with controller.toml changed on the target"
echo "# changed on the robot" >>"$target/etc/locoman/controller.toml"
out=$("${deploy[@]}" --package "$work/locoman_${v2}_amd64.deb" 2>&1 | tee -a "$log") || fail "second deploy"
[ "$(installed)" = "$v2" ] || fail "installed $(installed), not $v2"
grep -q "# changed on the robot" "$target/etc/locoman/controller.toml" || fail "controller.toml overwritten"
grep -q "/etc/locoman/controller.toml differs from the package's version (kept" <<<"$out" ||
  fail "the changed controller.toml was not reported"
grep -q "up: robot side PASSIVE" <<<"$out" || fail "not up after the upgrade"
[ "$(cat "$target/var/lib/locoman/releases/previous")" = "locoman_${v1}_amd64.deb" ] || fail "previous not recorded"

step "roll back to $v1"
out=$("${deploy[@]}" --rollback 2>&1 | tee -a "$log") || fail "rollback"
[ "$(installed)" = "$v1" ] || fail "installed $(installed) after the rollback, not $v1"
grep -q "up: robot side PASSIVE" <<<"$out" || fail "not up after the rollback"
grep -q "# changed on the robot" "$target/etc/locoman/controller.toml" || fail "rollback overwrote controller.toml"

step "roll back again: to $v2"
"${deploy[@]}" --rollback >>"$log" 2>&1 || fail "second rollback"
[ "$(installed)" = "$v2" ] || fail "installed $(installed) after the second rollback, not $v2"

step "an armed robot is not redeployed without --force"
# An operator asks for stance: the controller stands the robot up and arms the robot side.
printf '[[step]]\nat = 0\nmode = "stance"\n[[step]]\nat = 4\n' >"$target/tmp/stance.toml"
chroot "$target" locoman-teleop --scenario /tmp/stance.toml >>"$log" 2>&1 &
pids+=($!)
for _ in $(seq 30); do
  chroot "$target" locoman-watch --seconds 0.5 --expect armed >>"$log" 2>&1 && break
done
chroot "$target" locoman-watch --seconds 0.5 --expect armed >>"$log" 2>&1 || fail "the robot side never armed"
if out=$("${deploy[@]}" --package "$LOCOMAN_DEPLOY_PACKAGE" 2>&1); then
  echo "$out" >>"$log"; fail "deployed over an ARMED robot side"
fi
echo "$out" >>"$log"
grep -q "the robot side is ARMED" <<<"$out" || fail "the refusal did not say why"
[ "$(installed)" = "$v2" ] || fail "the refused deploy changed the installed version"

say "deploy, upgrade, kept configuration, rollback, roll-forward, refusal while armed: all passed ($work)"
