#!/usr/bin/env bash
# Tries the Dockerfile's steps without a Docker engine: a clean Debian 12 root
# made by debootstrap (minbase, as bookworm-slim is), the project copied in as
# the build context would be (.dockerignore's exclusions), then exactly the
# build stage's commands, and the built server started in that root and asked
# for /healthz. It takes several minutes (the download and a full build), so
# it is not part of `scripts/deform.sh test`.
#
#   sudo scripts/docker-trial.sh            # a new root under /tmp
#   TRIAL_ROOT=/var/tmp/r scripts/docker-trial.sh   # reuse (or make) this root
#
# Needs root (debootstrap, chroot) and Debian's debootstrap package.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TRIAL_ROOT="${TRIAL_ROOT:-$(mktemp -d /tmp/deform-trial.XXXXXX)}"
MIRROR="${MIRROR:-http://deb.debian.org/debian}"
PORT="${PORT:-18080}"

log() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

if [ "$(id -u)" -ne 0 ]; then
  echo "docker-trial.sh needs root (debootstrap and chroot)" >&2
  exit 2
fi
command -v debootstrap >/dev/null || {
  log "installing debootstrap"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
}

if [ ! -f "$TRIAL_ROOT/etc/debian_version" ]; then
  log "debootstrap bookworm (minbase) into $TRIAL_ROOT"
  debootstrap --variant=minbase bookworm "$TRIAL_ROOT" "$MIRROR" >/dev/null
fi
# The host's resolver and CA certificates, so that apt and npm reach their
# registries from inside the root as they would from a container.
cp /etc/resolv.conf "$TRIAL_ROOT/etc/resolv.conf"

log "copying the build context (without what .dockerignore leaves out)"
rm -rf "$TRIAL_ROOT/src"
mkdir -p "$TRIAL_ROOT/src"
tar -C "$ROOT" --exclude=./build --exclude='./build-*' --exclude=./data \
    --exclude='*/node_modules' --exclude=./.git -cf - . | tar -C "$TRIAL_ROOT/src" -xf -

mounted=()
cleanup() {
  for m in "${mounted[@]}"; do umount -l "$m" 2>/dev/null || true; done
}
trap cleanup EXIT
for fs in proc sys dev; do
  mkdir -p "$TRIAL_ROOT/$fs"
  mount --bind "/$fs" "$TRIAL_ROOT/$fs"
  mounted+=("$TRIAL_ROOT/$fs")
done

# The build stage's RUN line of the Dockerfile, as it is written there.
build_step="$(awk '/^FROM .* AS build/{b=1} b&&/^RUN /{r=1} r{print} r&&!/\\$/{exit}' "$ROOT/Dockerfile" \
  | sed -e 's/^RUN //' -e 's/\\$//' | tr '\n' ' ')"
log "running the Dockerfile's build step in the root: $(echo "$build_step" | tr -s ' \n' ' ')"
chroot "$TRIAL_ROOT" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root \
  /bin/bash -c "cd /src && $build_step"

log "starting the built server in the root and asking /healthz"
chroot "$TRIAL_ROOT" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin \
  /src/build/server/deform-server --port "$PORT" --data-dir /tmp/trial-data \
  --web-dir /src/web >"$TRIAL_ROOT/tmp/trial-server.log" 2>&1 &
server=$!
ok=""
for _ in $(seq 1 50); do
  if curl -fsS "http://127.0.0.1:$PORT/healthz" 2>/dev/null; then ok=1; break; fi
  sleep 0.2
done
kill -TERM "$server" 2>/dev/null || true
wait "$server" 2>/dev/null || true
if [ -z "$ok" ]; then
  echo "the server built in $TRIAL_ROOT did not answer; its log:" >&2
  cat "$TRIAL_ROOT/tmp/trial-server.log" >&2
  exit 1
fi
echo
log "the Dockerfile's build steps work in a clean Debian 12 root ($TRIAL_ROOT)"
