#!/usr/bin/env bash
# Installs what the project needs (Debian 12 packages, npm test tools), builds
# it with CMake, and runs the service or the test suite.
#
#   scripts/deform.sh run [server flags...]   install, build, start deform-server
#   scripts/deform.sh test                    install, build, run the whole suite (ctest), the core
#                                             tests under two other OpenBLAS kernels, then
#                                             the sanitize and fuzz stages (what CI runs)
#   scripts/deform.sh sanitize [ctest args]   the C++ tests built with ASan and UBSan (clang)
#   scripts/deform.sh fuzz [seconds]          each libFuzzer target over fuzz/corpus (default 30 s)
#   scripts/deform.sh bench [bench flags...]  install, build, run the benchmark
#   scripts/deform.sh install | install-test | build
#
# Environment: BUILD_DIR (default ./build), BUILD_TYPE (default Release), JOBS,
# CMAKE_ARGS (extra configure arguments, e.g. -DDEFORM_BUILD_TESTS=OFF),
# SANITIZE_DIR (default BUILD_DIR-sanitize), FUZZ_SECONDS (test's fuzzing, default 30),
# DEFORM_QUICK=1 (test: the suite only, without the sanitize and fuzz stages).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build}
BUILD_TYPE=${BUILD_TYPE:-Release}
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
SANITIZE_DIR=${SANITIZE_DIR:-$BUILD_DIR-sanitize}

# Build and run-time packages.
PACKAGES=(
  cmake g++ make pkg-config ca-certificates curl ccache
  libeigen3-dev libcpp-httplib-dev nlohmann-json3-dev libspdlog-dev catch2
  libsuitesparse-dev libopenblas0-pthread libopenimageio-dev libcgal-dev zlib1g-dev
  prometheus-cpp-dev libpq-dev
)
# The sanitizer and fuzzing tree: clang with its sanitizer runtimes and
# libFuzzer, its OpenMP, and llvm-symbolizer for the reports' stack traces.
SANITIZER_PACKAGES=(clang-14 libclang-rt-14-dev libomp-14-dev llvm-14)
# The container test's tools (scripts/container-test.sh: Podman builds the
# image from the Dockerfile and runs it).
CONTAINER_PACKAGES=(podman runc debootstrap fuse-overlayfs uidmap jq)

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
# machine's own node is used when present), Debian's Chromium for the page,
# PostgreSQL for the session store's database tests (tests/postgres).
install_test() {
  if ! command -v node >/dev/null || ! command -v npm >/dev/null; then apt_install nodejs npm; fi
  apt_install chromium
  apt_install postgresql-15
  apt_install nginx
  apt_install "${CONTAINER_PACKAGES[@]}"
  npm_install tests/schema
  npm_install tests/web
  npm_install tests/docker
}

# Configures and builds the given targets (all when none are given), through
# ccache: a rebuild compiles only what changed, and the container image's
# build (scripts/container-test.sh) takes the objects this build made. Paths
# are hashed relative to the checkout, and files built with the precompiled
# headers are cached too (the sloppiness ccache asks for them).
build() {
  log "building ($BUILD_TYPE) in $BUILD_DIR"
  local launcher=()
  if command -v ccache >/dev/null; then
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
    export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$ROOT}
    export CCACHE_SLOPPINESS=${CCACHE_SLOPPINESS:-pch_defines,time_macros,include_file_mtime,include_file_ctime}
  fi
  # shellcheck disable=SC2086  # CMAKE_ARGS is a list of arguments
  cmake -S "$ROOT" -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE="$BUILD_TYPE" "${launcher[@]}" ${CMAKE_ARGS:-} >/dev/null
  local targets=()
  for t in "$@"; do targets+=(--target "$t"); done
  # ccache hashes the locale variables (the compiler's messages follow them):
  # the same ones in every build, the image's included.
  (
    unset LC_ALL LC_CTYPE LC_MESSAGES
    export LANG=C.UTF-8
    cmake --build "$BUILD_DIR" -j"$JOBS" "${targets[@]}"
  )
}

# One clang tree for the sanitizer suite and the fuzzers: every target with
# AddressSanitizer and UndefinedBehaviorSanitizer (the first report aborts),
# assertions on, the libraries at -O1 (the numerics stay fast enough) and the
# test sources at -O0 (half the build). No benchmarks.
build_sanitized() {
  log "building with ASan and UBSan (clang) in $SANITIZE_DIR"
  cmake -S "$ROOT" -B "$SANITIZE_DIR" -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
    -DDEFORM_SANITIZE=address,undefined -DDEFORM_BUILD_FUZZERS=ON -DDEFORM_BUILD_BENCH=OFF \
    -DDEFORM_TEST_COMPILE_OPTIONS=-O0 >/dev/null
  local targets=()
  for t in "$@"; do targets+=(--target "$t"); done
  cmake --build "$SANITIZE_DIR" -j"$JOBS" "${targets[@]}"
}

# Run-time options of the sanitizers, for the tests and the servers they start.
sanitizer_env() {
  export ASAN_OPTIONS=detect_leaks=1:check_initialization_order=1:strict_init_order=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  export ASAN_SYMBOLIZER_PATH=/usr/bin/llvm-symbolizer-14
}

# The C++ test programs (core, server unit and HTTP tests, named "core..." and
# "server..."), under the sanitizers; the node and browser checks add nothing here.
run_sanitized_tests() {
  sanitizer_env
  log "running the C++ tests under ASan and UBSan"
  ctest --test-dir "$SANITIZE_DIR" --output-on-failure --timeout 900 -j"$JOBS" -R '^(core|server)' "$@"
}

# Runs every fuzzer for `seconds` over its committed corpus (fuzz/corpus/<target>),
# all at once; what they add goes to a temporary folder, crashes to
# SANITIZE_DIR/fuzz-artifacts. Fails when any fuzzer finds a crash, a
# sanitizer report, a leak, an uncaught exception, a slow input (10 s) or an
# allocation over 256 MB (the image decoder is given a 16,384-pixel limit).
run_fuzzers() {
  local seconds=$1 work artifacts=$SANITIZE_DIR/fuzz-artifacts status=0
  work=$(mktemp -d)
  mkdir -p "$artifacts"
  sanitizer_env
  log "fuzzing for ${seconds} s: fuzz_json, fuzz_mesh_text, fuzz_image, fuzz_http"
  local pids=() names=()
  for name in fuzz_json fuzz_mesh_text fuzz_image fuzz_http; do
    local dict=()
    [ -f "$ROOT/fuzz/$name.dict" ] && dict=(-dict="$ROOT/fuzz/$name.dict")
    mkdir -p "$work/$name"
    "$SANITIZE_DIR/fuzz/$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -malloc_limit_mb=256 -print_final_stats=1 -artifact_prefix="$artifacts/$name-" "${dict[@]}" \
      "$work/$name" "$ROOT/fuzz/corpus/$name" >"$work/$name.log" 2>&1 &
    pids+=($!)
    names+=("$name")
  done
  for i in "${!pids[@]}"; do
    if wait "${pids[$i]}"; then
      printf '%s: %s\n' "${names[$i]}" "$(grep -m1 '^Done' "$work/${names[$i]}.log")"
    else
      status=1
      echo "${names[$i]} failed (reproduce: $SANITIZE_DIR/fuzz/${names[$i]} <artifact>):" >&2
      grep -v -e '^#' -e '^libpng' "$work/${names[$i]}.log" | tail -n 60 >&2
    fi
  done
  rm -rf "$work"
  return "$status"
}

# Reruns the core numeric tests (core_tests) with OpenBLAS kernels other than
# the one this processor picks, so that a tolerance that only the local
# kernel's rounding meets fails here rather than on a user's machine:
# Haswell (AVX2, when the processor has it) and Prescott (SSE3 only).
run_blas_kernels() {
  local tests=$BUILD_DIR/tests/core/core_tests status=0 kernels=(Prescott)
  grep -qw avx2 /proc/cpuinfo && kernels=(Haswell Prescott)
  for kernel in "${kernels[@]}"; do
    log "core numeric tests with OPENBLAS_CORETYPE=$kernel"
    if ! OPENBLAS_CORETYPE=$kernel "$tests" --reporter compact >"$BUILD_DIR/core-$kernel.log" 2>&1; then
      grep -v '^Filters' "$BUILD_DIR/core-$kernel.log" | tail -n 60 >&2
      status=1
    fi
    tail -n 1 "$BUILD_DIR/core-$kernel.log"
  done
  return "$status"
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
    # OpenMP's waiting threads sleep rather than spin (as in the Dockerfile):
    # with more request threads than cores, spinning made solves far slower.
    # Two malloc arenas give memory back to the system far better than one
    # per thread, and huge pages for malloc's mappings make the pin
    # precomputation of a large mesh far cheaper (see the Dockerfile).
    OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE} MALLOC_ARENA_MAX=${MALLOC_ARENA_MAX:-2} \
      GLIBC_TUNABLES=${GLIBC_TUNABLES:-glibc.malloc.hugetlb=1} \
      exec "$BUILD_DIR/server/deform-server" "$@"
    ;;
  test)
    install_build
    install_test
    [ "${DEFORM_QUICK:-0}" = 1 ] || apt_install "${SANITIZER_PACKAGES[@]}"
    build
    log "running the test suite"
    ctest --test-dir "$BUILD_DIR" --output-on-failure --timeout 600 -j"$JOBS" "$@"
    run_blas_kernels
    if [ "${DEFORM_QUICK:-0}" != 1 ]; then
      build_sanitized
      run_sanitized_tests
      run_fuzzers "${FUZZ_SECONDS:-30}"
    fi
    ;;
  sanitize)
    install_build
    apt_install "${SANITIZER_PACKAGES[@]}"
    build_sanitized
    run_sanitized_tests "$@"
    ;;
  fuzz)
    install_build
    apt_install "${SANITIZER_PACKAGES[@]}"
    build_sanitized fuzzers
    run_fuzzers "${1:-30}"
    ;;
  bench)
    install_build
    build deform_bench deform-server
    exec "$BUILD_DIR/bench/deform-bench" "$@"
    ;;
  *)
    sed -n '2,17p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    [ -z "$cmd" ] || [ "$cmd" = help ] || [ "$cmd" = --help ] || exit 2
    ;;
esac
