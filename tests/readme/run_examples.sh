#!/usr/bin/env bash
# Runs the curl examples of the README's API section, as written, against a
# real deform-server on a free loopback port: every ```sh block between
# "## The API" and the next top-level section, in order, in one shell (later
# blocks use the variables of earlier ones), from the repository's root (the
# uploads read data/). Only the port and /tmp/ are rewritten: the examples'
# files go to a temporary folder.
#
# Fails when a block fails, when a request answers 4xx or 5xx (curl runs with
# --fail-with-body), when an answer carries an error or a null coordinate,
# or when a picture the examples save is not a PNG or GIF.
#
#   tests/readme/run_examples.sh path/to/deform-server
#   KEEP_EXAMPLES=1 tests/readme/run_examples.sh ...   keeps the pictures and answers
set -euo pipefail

server=${1:?usage: run_examples.sh path/to/deform-server}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
work=$(mktemp -d)
pid=
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
  if [ -n "${KEEP_EXAMPLES:-}" ]; then echo "outputs kept in $work" >&2; else rm -rf "$work"; fi
}
trap cleanup EXIT

"$server" --host 127.0.0.1 --port 0 --data-dir "$work/data" --threads 4 >"$work/server.out" 2>"$work/server.err" &
pid=$!
port=
for _ in $(seq 1 100); do
  port=$(sed -nE 's|^deform-server listening on http://127\.0\.0\.1:([0-9]+)/.*|\1|p' "$work/server.out")
  [ -n "$port" ] && break
  kill -0 "$pid" 2>/dev/null || { cat "$work/server.err" >&2; echo "the server did not start" >&2; exit 1; }
  sleep 0.1
done
[ -n "$port" ] || { echo "the server did not print its port within 10 s" >&2; exit 1; }

# The blocks of the API section, with the port and /tmp/ rewritten.
awk '/^## The API/ { api = 1; next } /^## / { api = 0 }
     api && /^```sh$/ { block = 1; n++; print "echo \"--- example block " n "\" >&2"; next }
     block && /^```$/ { block = 0; next }
     block { print }' "$root/README.md" |
  sed -e "s|http://127\.0\.0\.1:8080|http://127.0.0.1:$port|g" -e "s|/tmp/|$work/|g" >"$work/examples.sh"
blocks=$(grep -c '^echo "--- example block' "$work/examples.sh" || true)
[ "$blocks" -gt 0 ] || { echo "no example blocks found in README.md" >&2; exit 1; }

# No pipefail: the examples cut long answers with head, which ends curl with
# a broken pipe; a failed request still shows as the error body in the output.
cat >"$work/run.sh" <<PRELUDE
set -eu
curl() { command curl --fail-with-body --max-time 120 "\$@"; }
cd "$root"
PRELUDE
cat "$work/examples.sh" >>"$work/run.sh"
echo 'echo "--- all example blocks ran" >&2' >>"$work/run.sh"

status=0
timeout 300 bash "$work/run.sh" >"$work/answers.txt" 2>"$work/trace.txt" || status=$?
if [ "$status" -ne 0 ]; then
  echo "an example failed (exit $status); its output:" >&2
  tail -n 30 "$work/answers.txt" >&2
  tail -n 30 "$work/trace.txt" >&2
  exit 1
fi
if grep -n '"error"' "$work/answers.txt" >&2; then
  echo "an example was answered with an error" >&2
  exit 1
fi
if grep -nE '\[null|null\]' "$work/answers.txt" >&2; then
  echo "an example answered a null coordinate" >&2
  exit 1
fi
pictures=0
for f in "$work"/*.png "$work"/*.gif; do
  [ -e "$f" ] || continue
  case $f in
    *.png) head -c 8 "$f" | od -An -tx1 | tr -d ' \n' | grep -q '^89504e470d0a1a0a$' ;;
    *.gif) head -c 4 "$f" | grep -q 'GIF8' ;;
  esac || { echo "$(basename "$f") is not the picture its name says" >&2; exit 1; }
  pictures=$((pictures + 1))
done
[ "$pictures" -gt 0 ] || { echo "the examples saved no picture" >&2; exit 1; }
echo "$blocks example blocks ran; $pictures pictures checked"
echo "1 passed, 0 failed"
