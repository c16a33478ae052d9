#!/usr/bin/env bash
# Builds the container image from the repository's Dockerfile with Podman and
# tests it for real: the server starts in it on a free loopback port with a
# fresh data volume, answers the API (a JSON mesh, pins, a deform, a picture
# cut out and rendered, the other picture formats decoded), runs as uid 10001,
# stops cleanly and quickly on SIGTERM, and a new container on the same volume
# serves the shapes made before. The containers are removed afterwards; the
# images are kept, so a second run reuses the base image and the build cache.
#
#   sudo scripts/container-test.sh
#
# Installs what it needs from Debian (podman runc debootstrap fuse-overlayfs
# uidmap curl jq) and, when there is no debian:bookworm-slim image, makes one
# with debootstrap (no registry is needed). Needs root. Exits 0 when every
# check passed, 1 when one failed, and 77 (skipped) when Podman cannot be
# installed or run here.
#
# Environment: DEFORM_IMAGE (default localhost/deform:latest), MIRROR (the
# Debian mirror for debootstrap; default: the host's apt source, else
# deb.debian.org), BUILD_TIMEOUT (the image build's limit, seconds, default
# 2700: a cold build takes 10-20 minutes on two busy cores).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
IMAGE=${DEFORM_IMAGE:-localhost/deform:latest}
BASE_IMAGE=docker.io/library/debian:bookworm-slim
BUILD_TIMEOUT=${BUILD_TIMEOUT:-2700}
SKIP=77
PACKAGES=(podman runc debootstrap fuse-overlayfs uidmap curl jq ca-certificates)

passed=0
failed=0
containers=()
work=""

now_ms() { local t=${EPOCHREALTIME/./}; echo $((t / 1000)); }
START_MS=$(now_ms)
elapsed() { local ms=$(($(now_ms) - $1)); printf '%d.%01d s' $((ms / 1000)) $((ms % 1000 / 100)); }

step_ms=0
step() { step_ms=$(now_ms); printf '==> %s\n' "$*"; }
# Records one check: its name and how long its step has taken so far.
pass() { passed=$((passed + 1)); printf '  ok   %s (%s)\n' "$*" "$(elapsed "$step_ms")"; }
fail() {
  failed=$((failed + 1))
  printf '  FAIL %s\n' "$*"
  for id in "${containers[@]}"; do
    printf -- '--- log of container %s:\n' "${id:0:12}"
    podman --runtime runc logs "$id" 2>&1 | tail -n 40 || true
  done
  printf '%d passed, %d failed\n' "$passed" "$failed"
  exit 1
}
skip() {
  printf 'SKIPPED: %s\n' "$*"
  exit "$SKIP"
}

pod() { podman --runtime runc "$@"; }

cleanup() {
  for id in "${containers[@]}"; do pod rm -f -t 5 "$id" >/dev/null 2>&1 || true; done
  if [ -n "$work" ]; then rm -rf "$work"; fi
}
trap cleanup EXIT

# --- what the test needs on the host ---------------------------------------

# As scripts/deform.sh does: only the missing packages, without recommends.
apt_install() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "  installing ${missing[*]}"
  apt-get update -qq &&
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# Podman's default ulimits cannot be set in these (unprivileged-kernel)
# environments: "setrlimit ... Operation not permitted".
configure_podman() {
  local conf=/etc/containers/containers.conf
  mkdir -p /etc/containers
  if [ -f "$conf" ] && grep -Eq '^[[:space:]]*default_ulimits[[:space:]]*=' "$conf"; then return 0; fi
  echo "  adding default_ulimits = [] to $conf"
  if [ -f "$conf" ] && grep -Eq '^[[:space:]]*\[containers\]' "$conf"; then
    sed -i '0,/^[[:space:]]*\[containers\]/s//[containers]\ndefault_ulimits = []/' "$conf"
  else
    printf '\n[containers]\ndefault_ulimits = []\n' >>"$conf"
  fi
}

# The host's Debian mirror (deb822 or one-line sources), else Debian's default.
debian_mirror() {
  local uri=""
  if [ -f /etc/apt/sources.list.d/debian.sources ]; then
    uri=$(awk '/^URIs:/ { for (i = 2; i <= NF; i++) if ($i !~ /security/) { print $i; exit } }' \
      /etc/apt/sources.list.d/debian.sources)
  fi
  if [ -z "$uri" ] && [ -f /etc/apt/sources.list ]; then
    uri=$(awk '$1 == "deb" && $0 !~ /security/ { for (i = 2; i <= NF; i++) if ($i ~ /^https?:/) { print $i; exit } }' \
      /etc/apt/sources.list)
  fi
  echo "${uri:-http://deb.debian.org/debian}"
}

# Makes a debootstrap root like Debian's published bookworm-slim: no package
# cache or lists, and (through dpkg's path filters, for later installs too)
# no documentation but the copyright files, no manuals, no translations.
slim_root() {
  local r=${1:?}
  [ -f "$r/etc/debian_version" ] || fail "slim_root: $r is not a Debian root"
  printf '%s\n' 'path-exclude /usr/share/doc/*' 'path-include /usr/share/doc/*/copyright' \
    'path-exclude /usr/share/groff/*' 'path-exclude /usr/share/info/*' 'path-exclude /usr/share/linda/*' \
    'path-exclude /usr/share/lintian/*' 'path-exclude /usr/share/locale/*' 'path-exclude /usr/share/man/*' \
    >"$r/etc/dpkg/dpkg.cfg.d/docker"
  rm -rf "$r"/var/cache/apt/archives/*.deb "$r"/var/cache/apt/*.bin "$r"/var/lib/apt/lists/*
  find "$r/usr/share/doc" -mindepth 1 ! -type d ! -name copyright -delete
  find "$r/usr/share/doc" -mindepth 1 -type d -empty -delete
  for d in groff info linda lintian locale man; do
    rm -rf "${r:?}/usr/share/$d"/*
  done
}

step "host tools"
[ "$(id -u)" -eq 0 ] || skip "container-test.sh needs root (Podman as root, debootstrap, the volume's owner); run it with sudo"
if ! command -v apt-get >/dev/null; then
  for tool in podman runc curl jq; do
    command -v "$tool" >/dev/null || skip "no apt-get to install $tool, and $tool is not installed"
  done
else
  apt_install "${PACKAGES[@]}" || skip "the Debian packages ${PACKAGES[*]} could not be installed"
fi
configure_podman
pod info >/dev/null 2>&1 || skip "podman --runtime runc cannot run here: $(pod info 2>&1 | tail -n 1)"
pass "podman $(podman version --format '{{.Client.Version}}'), runc, curl and jq are there"

work=$(mktemp -d /var/tmp/deform-container-test.XXXXXX)

step "base image $BASE_IMAGE"
if pod image exists "$BASE_IMAGE"; then
  pass "present"
else
  mirror=${MIRROR:-$(debian_mirror)}
  echo "  debootstrap --variant=minbase bookworm from $mirror"
  timeout --foreground 1200 debootstrap --variant=minbase bookworm "$work/rootfs" "$mirror" >"$work/debootstrap.log" 2>&1 || {
    tail -n 20 "$work/debootstrap.log"
    fail "debootstrap failed"
  }
  slim_root "$work/rootfs"
  tar -C "$work/rootfs" -c . | pod import - "$BASE_IMAGE" >/dev/null 2>>"$work/podman.log" ||
    fail "podman import failed: $(tail -n 5 "$work/podman.log")"
  rm -rf "$work/rootfs"
  pass "made with debootstrap and imported"
fi

step "build $IMAGE from $ROOT/Dockerfile"
previous=$(pod image inspect --format '{{.Id}}' "$IMAGE" 2>/dev/null || true)
# The host's ccache is lent to the compile, which then takes the objects that
# scripts/deform.sh build made of the same sources (same Debian compiler,
# paths hashed relative to the checkout) instead of compiling them again.
build_args=()
host_cache=$(command -v ccache >/dev/null && ccache -k cache_dir 2>/dev/null || true)
if [ -n "$host_cache" ] && [ -d "$host_cache" ]; then
  echo "  lending the host's ccache ($host_cache)"
  build_args=(-v "$host_cache:/ccache-host" --build-arg CCACHE_DIR=/ccache-host)
fi
if ! timeout --foreground "$BUILD_TIMEOUT" podman --runtime runc build --pull=never --network host --format docker \
  "${build_args[@]}" -t "$IMAGE" -f "$ROOT/Dockerfile" "$ROOT" >"$work/build.log" 2>&1; then
  tail -n 60 "$work/build.log"
  fail "podman build failed (or took over $BUILD_TIMEOUT s)"
fi
# What the build reused: cached steps, ccache's hits, and the run stage's libraries.
echo "  $(grep -c '^--> Using cache' "$work/build.log" || true) steps from the build cache"
grep -E '^ *(Hits|Misses): |^[0-9]+ shared objects \(' "$work/build.log" | sed 's/^ */  /' || true
pass "built"
# The image this build replaced, now untagged, is removed (the build cache stays).
current=$(pod image inspect --format '{{.Id}}' "$IMAGE")
if [ -n "$previous" ] && [ "$previous" != "$current" ]; then pod rmi "$previous" >/dev/null 2>&1 || true; fi
size=$(pod image inspect --format '{{.Size}}' "$IMAGE")
echo "  image size: $size bytes ($((size / 1000000)) MB)"
# The run stage holds the server and its libraries only, not the
# -dev packages and compilers of the build stage.
[ "$size" -lt 700000000 ] || fail "the image is $((size / 1000000)) MB, expected under 700 MB"
pass "image is $((size / 1000000)) MB"

# --- the running container ---------------------------------------------------

free_port() {
  local p
  for _ in $(seq 1 50); do
    p=$((20000 + RANDOM % 20000))
    if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then echo "$p"; return 0; fi
  done
  return 1
}
PORT=$(free_port) || fail "no free loopback port found"
BASE="http://127.0.0.1:$PORT"
volume="$work/data"
mkdir -p "$volume"
chown 10001:10001 "$volume"

# Starts a container on the volume; its id in $cid.
start_container() {
  cid=$(pod run -d --network host -e DEFORM_HOST=127.0.0.1 -e DEFORM_PORT="$PORT" \
    -v "$volume:/data" "$IMAGE" 2>>"$work/podman.log") || fail "podman run failed: $(tail -n 5 "$work/podman.log")"
  containers+=("$cid")
}

wait_healthy() {
  local deadline=$(($(now_ms) + 60000))
  until curl -fsS --max-time 2 "$BASE/healthz" >/dev/null 2>&1; do
    [ "$(pod inspect --format '{{.State.Running}}' "$1")" = true ] || fail "the container exited before answering /healthz"
    [ "$(now_ms)" -lt "$deadline" ] || fail "no answer on $BASE/healthz within 60 s"
    sleep 0.2
  done
}

# api METHOD PATH [curl args...]: the answer's body in $work/body, its status
# and content type in $work/status.
api() {
  local method=$1 path=$2
  shift 2
  curl -sS --max-time 60 -X "$method" -o "$work/body" -w '%{http_code} %{content_type}' "$@" "$BASE$path" \
    >"$work/status" || fail "$method $path: no answer"
}
body() { cat "$work/body"; }
status() { cut -d' ' -f1 "$work/status"; }
content_type() { cut -d' ' -f2- "$work/status"; }
expect_status() {
  [ "$(status)" = "$1" ] || fail "$2: status $(status), expected $1: $(head -c 300 "$work/body")"
}

step "start a container on 127.0.0.1:$PORT with a new volume"
start_container
wait_healthy "$cid"
pass "/healthz answers"
pod healthcheck run "$cid" >>"$work/podman.log" 2>&1 || fail "the image's HEALTHCHECK reports unhealthy"
pass "the image's HEALTHCHECK passes on DEFORM_PORT=$PORT"

step "process user"
pid=$(pod inspect --format '{{.State.Pid}}' "$cid")
comm=$(cat "/proc/$pid/comm")
uid=$(awk '/^Uid:/ { print $2 }' "/proc/$pid/status")
[ "$comm" = deform-server ] || fail "the container's process is $comm, not deform-server"
[ "$uid" = 10001 ] || fail "deform-server runs as uid $uid, expected 10001"
pass "deform-server runs as uid 10001"

step "API: sample, mesh shape, pins, deform"
api GET /v1/sample
expect_status 200 "GET /v1/sample"
sample=$(body)
[ "$(jq '.mesh.vertices | length' <<<"$sample")" -gt 0 ] || fail "GET /v1/sample has no vertices"
pass "GET /v1/sample"
# A 2x1 bar of four triangles; the left end is held and the right end moved.
mesh='{"name":"bar","mesh":{"vertices":[[0,0],[1,0],[2,0],[0,1],[1,1],[2,1]],
  "triangles":[[0,1,4],[0,4,3],[1,2,5],[1,5,4]]}}'
api POST /v1/shapes -H 'Content-Type: application/json' --data-binary "$mesh"
expect_status 201 "POST /v1/shapes (mesh)"
shape=$(body)
bar=$(jq -r .id <<<"$shape")
pass "POST /v1/shapes made shape $bar"
api PUT "/v1/shapes/$bar/pins" -H 'Content-Type: application/json' \
  --data-binary '{"pins":[{"vertex":0},{"vertex":3},{"vertex":2},{"vertex":5}]}'
expect_status 200 "PUT pins"
pass "PUT /v1/shapes/$bar/pins"
api POST "/v1/shapes/$bar/deform" -H 'Content-Type: application/json' \
  --data-binary '{"method":"arap","targets":[[0,0],[0,1],[2.2,0.5],[2.2,1.5]],"iterations":20}'
expect_status 200 "POST deform"
deformed=$(body)
jq -e '(.vertices | length) == 6 and all(.vertices[][]; type == "number" and (isinfinite | not) and (isnan | not))
       and .vertices[2][0] > 2.0' <<<"$deformed" >/dev/null ||
  fail "the deform answer has no 6 finite, moved vertices: $(head -c 300 <<<"$deformed")"
pass "POST /v1/shapes/$bar/deform: 6 finite vertices, the moved end followed"

step "API: picture cut-out and render"
puffin="$ROOT/data/puffin.png"
[ -f "$puffin" ] || fail "missing test data $puffin"
api POST '/v1/shapes?name=puffin' -H 'Content-Type: image/png' --data-binary "@$puffin"
expect_status 201 "POST /v1/shapes (puffin.png)"
cut=$(body)
puffin_id=$(jq -r .id <<<"$cut")
width=$(jq .image.width <<<"$cut")
height=$(jq .image.height <<<"$cut")
jq -e '.image.width > 0 and .image.height > 0' <<<"$cut" >/dev/null ||
  fail "the cut-out has no picture size: $(head -c 300 <<<"$cut")"
pass "puffin.png cut out into shape $puffin_id (${width}x$height)"
api GET "/v1/shapes/$puffin_id/render.png?viewport=source"
expect_status 200 "GET render.png"
[ "$(content_type)" = image/png ] || fail "render.png is $(content_type)"
[ "$(head -c 8 "$work/body" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "render.png has no PNG signature"
# IHDR: width and height, big-endian, at bytes 16-23.
[ "$(od -An -tu1 -j16 -N8 "$work/body" | awk '{ print $1*16777216+$2*65536+$3*256+$4 "x" $5*16777216+$6*65536+$7*256+$8 }')" \
  = "${width}x$height" ] || fail "render.png is not ${width}x$height"
pass "render.png is a ${width}x$height PNG"
# Each decoder OpenImageIO has for the accepted formats works in the trimmed
# image (the fuzzer's small seed pictures); the GIF is fully transparent, so
# it decodes but leaves nothing to cut out.
for entry in rgb_4x4.jpg:jpeg:201 rgba_4x4.webp:webp:201 rgba_4x4.tif:tiff:201 rgb_2x2.bmp:bmp:201 \
  transparent_1x1.gif:gif:422; do
  IFS=: read -r file type code <<<"$entry"
  api POST '/v1/shapes?name=format' -H "Content-Type: image/$type" \
    --data-binary "@$ROOT/fuzz/corpus/fuzz_image/$file"
  expect_status "$code" "POST /v1/shapes ($file)"
  if [ "$code" = 422 ]; then
    [ "$(jq -r .error.code "$work/body")" = invalid_image ] || fail "$file was not decoded: $(body)"
  fi
done
pass "JPEG, WebP, TIFF, BMP and GIF pictures decode"
api GET "/v1/shapes/$bar"
pins_before=$(jq -c .pins "$work/body")
pinned=$(jq -c '[.pins[].vertex]' "$work/body")

step "stop with SIGTERM (podman stop -t 20)"
stop_ms=$(now_ms)
timeout 60 podman --runtime runc stop -t 20 "$cid" >/dev/null 2>>"$work/podman.log" || fail "podman stop failed"
stop_time=$(($(now_ms) - stop_ms))
code=$(pod inspect --format '{{.State.ExitCode}}' "$cid")
[ "$code" = 0 ] || fail "the server exited with $code on SIGTERM"
[ "$stop_time" -lt 5000 ] || fail "the stop took $stop_time ms (over 5 s: SIGTERM was not handled)"
pass "exited with 0 in $stop_time ms"
pod rm "$cid" >/dev/null 2>>"$work/podman.log"

step "a new container on the same volume"
start_container
wait_healthy "$cid"
api GET "/v1/shapes/$bar"
expect_status 200 "GET /v1/shapes/$bar after the restart"
again=$(body)
[ "$(jq -r .id <<<"$again")" = "$bar" ] || fail "the shape came back with id $(jq -r .id <<<"$again")"
[ "$(jq -c .pins <<<"$again")" = "$pins_before" ] || fail "pins $(jq -c .pins <<<"$again"), expected $pins_before"
pass "shape $bar is served with its pins (vertices $pinned)"
api GET "/v1/shapes/$puffin_id"
expect_status 200 "GET /v1/shapes/$puffin_id after the restart"
api GET "/v1/shapes/$puffin_id/render.png?viewport=source"
expect_status 200 "GET render.png after the restart"
pass "the puffin shape $puffin_id renders again"
timeout 60 podman --runtime runc stop -t 20 "$cid" >/dev/null 2>>"$work/podman.log" || fail "podman stop failed"
pod rm "$cid" >/dev/null 2>>"$work/podman.log"
containers=()
pass "containers stopped and removed"

echo "total $(elapsed "$START_MS"); image $IMAGE: $((size / 1000000)) MB"
echo "$passed passed, $failed failed"
