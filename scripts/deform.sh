#!/usr/bin/env bash
# Installs what the project needs (Debian 12 packages, npm test tools), builds
# it with CMake, and runs the service or the test suite.
#
#   scripts/deform.sh run [server flags...]   install, build, start deform-server
#   scripts/deform.sh test                    install, build, run the whole suite (ctest)
#   scripts/deform.sh bench [bench flags...]  install, build, run the benchmark
#   scripts/deform.sh install | install-test | build
#
# Environment: BUILD_DIR (default ./build), BUILD_TYPE (default Release), JOBS,
# CMAKE_ARGS (extra configure arguments, e.g. -DDEFORM_BUILD_TESTS=OFF).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build}
BUILD_TYPE=${BUILD_TYPE:-Release}
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}

# Build and run-time packages.
PACKAGES=(
  cmake g++ make pkg-config ca-certificates curl
  libeigen3-dev libcpp-httplib-dev nlohmann-json3-dev libspdlog-dev catch2
  libsuitesparse-dev libopenblas0-pthread libopenimageio-dev libcgal-dev zlib1g-dev
)

log() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
    echo "need root to install packages: $*" >&2
    exit 1
  fi
}

# Installs the Debian packages that are missing; does nothing when all are there.
apt_install() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  log "installing ${missing[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

install_build() { apt_install "${PACKAGES[@]}"; }

# Installs a test folder's npm packages when its lock file changed since the last install.
npm_install() {
  local dir="$ROOT/$1"
  if [ ! -f "$dir/node_modules/.package-lock.json" ] || [ "$dir/package-lock.json" -nt "$dir/node_modules/.package-lock.json" ]; then
    log "installing the npm test tools of $1"
    (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
  fi
}

# Test tools: Node.js for the protocol validators and the browser tests (the
# machine's own node is used when present), Debian's Chromium for the page.
install_test() {
  if ! command -v node >/dev/null || ! command -v npm >/dev/null; then apt_install nodejs npm; fi
  apt_install chromium
  apt_install nginx
  npm_install tests/schema
  npm_install tests/web
  npm_install tests/docker
}

# Configures and builds the given targets (all when none are given).
build() {
  log "building ($BUILD_TYPE) in $BUILD_DIR"
  # shellcheck disable=SC2086  # CMAKE_ARGS is a list of arguments
  cmake -S "$ROOT" -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE="$BUILD_TYPE" ${CMAKE_ARGS:-} >/dev/null
  local targets=()
  for t in "$@"; do targets+=(--target "$t"); done
  cmake --build "$BUILD_DIR" -j"$JOBS" "${targets[@]}"
}

cmd=${1:-}
[ $# -gt 0 ] && shift
case "$cmd" in
  install) install_build ;;
  install-test) install_test ;;
  build) install_build; build ;;
  run)
    install_build
    build deform-server
    exec "$BUILD_DIR/server/deform-server" "$@"
    ;;
  test)
    install_build
    install_test
    build
    log "running the test suite"
    ctest --test-dir "$BUILD_DIR" --output-on-failure --timeout 600 "$@"
    ;;
  bench)
    install_build
    build deform_bench deform-server
    exec "$BUILD_DIR/bench/deform-bench" "$@"
    ;;
  *)
    sed -n '2,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    [ -z "$cmd" ] || [ "$cmd" = help ] || [ "$cmd" = --help ] || exit 2
    ;;
esac
