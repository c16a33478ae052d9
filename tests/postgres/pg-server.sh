#!/usr/bin/env bash
# A throwaway PostgreSQL server for the tests: Debian's PostgreSQL (15),
# initialized into DIR/data with trust authentication and the superuser
# "postgres", listening on a Unix socket only.
#
#   tests/postgres/pg-server.sh start DIR [SOCKETDIR]   start (or reuse) it; prints its URL
#   tests/postgres/pg-server.sh stop DIR                stop it; remove its data and socket dir
#   tests/postgres/pg-server.sh restart DIR             stop and start it again, keeping its data
#   tests/postgres/pg-server.sh pause DIR               stop it, keeping its data
#   tests/postgres/pg-server.sh resume DIR              start a paused one again
#   tests/postgres/pg-server.sh url DIR                 print its URL
#
# The URL (also written to DIR/url) is
#   postgresql:///postgres?host=SOCKETDIR&user=postgres
# A Unix socket's path is limited to 107 bytes, so SOCKETDIR is short: the
# one given, else DIR/sock when that is short enough, else a new
# /tmp/deform-pg.XXXXXX; it is recorded in DIR/socketdir.
#
# `start` reuses a server that is running on DIR, and cleans a DIR left by a
# run that was killed. As root, the server runs as the user "postgres"
# (which Debian's package creates; "nobody" without it), otherwise as the
# current user; when that user cannot reach DIR, DIR is made a link to a
# folder in /tmp that it can.
set -euo pipefail

PORT=5432
# The socket file's name is SOCKETDIR/.s.PGSQL.5432 (14 more bytes).
MAX_SOCKET_DIR=90

die() { echo "pg-server: $*" >&2; exit 1; }

usage() {
  sed -n '2,23p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

# The directory of initdb, pg_ctl, postgres and pg_isready.
find_bindir() {
  local candidates=() dir
  if command -v pg_config >/dev/null; then candidates+=("$(pg_config --bindir)"); fi
  while IFS= read -r dir; do candidates+=("$dir"); done < <(printf "%s\n" /usr/lib/postgresql/*/bin | sort -rV)
  for dir in "${candidates[@]}"; do
    if [ -x "$dir/initdb" ] && [ -x "$dir/pg_ctl" ] && [ -x "$dir/postgres" ] && [ -x "$dir/pg_isready" ]; then
      echo "$dir"
      return 0
    fi
  done
  die "PostgreSQL's server programs (initdb, pg_ctl, postgres) were not found in ${candidates[*]:-/usr/lib/postgresql/*/bin}: apt-get install postgresql-15"
}

# The user the server runs as: empty for the current one.
run_user() {
  [ "$(id -u)" -eq 0 ] || return 0
  if id -u postgres >/dev/null 2>&1; then echo postgres; else echo nobody; fi
}

as_server_user() {
  if [ -n "$RUN_USER" ]; then "$RUNUSER" -u "$RUN_USER" -- "$@"; else "$@"; fi
}

# Makes a directory owned by the server's user, readable only by it.
make_owned_dir() {
  mkdir -p "$1"
  if [ -n "$RUN_USER" ]; then chown "$RUN_USER" "$1"; fi
  chmod 700 "$1"
  if [ -n "$RUN_USER" ]; then
    [ "$(stat -c %U "$1")" = "$RUN_USER" ] || die "$1 is not owned by $RUN_USER"
  else
    [ -O "$1" ] || die "$1 belongs to another user"
  fi
}

url() { echo "postgresql:///postgres?host=$1&user=postgres"; }

ready() {
  "$BINDIR/pg_isready" -q -h "$1" -p "$PORT" -U postgres -d postgres
}

running() {
  [ -f "$DIR/data/postmaster.pid" ] && [ -f "$DIR/socketdir" ] &&
    as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" status >/dev/null 2>&1 &&
    ready "$(cat "$DIR/socketdir")"
}

# The socket directory of a new server on DIR.
choose_socket_dir() {
  local given=${1:-}
  if [ -n "$given" ]; then
    [ ${#given} -le $MAX_SOCKET_DIR ] || die "socket directory $given is longer than $MAX_SOCKET_DIR bytes"
    echo "$given"
  elif [ ${#DIR} -le $((MAX_SOCKET_DIR - 5)) ]; then
    echo "$DIR/sock"
  else
    mktemp -d /tmp/deform-pg.XXXXXX
  fi
}

# Removes what a server on DIR left: its data, URL and socket directory.
clean() {
  if [ -f "$DIR/socketdir" ]; then
    local socket_dir
    socket_dir=$(cat "$DIR/socketdir")
    # Only a directory of ours: the sockets and lock files a server leaves.
    if [ -d "$socket_dir" ]; then
      rm -f "$socket_dir/.s.PGSQL.$PORT" "$socket_dir/.s.PGSQL.$PORT.lock"
      rmdir "$socket_dir" 2>/dev/null || echo "pg-server: $socket_dir is not empty; left as it is" >&2
    fi
  fi
  rm -rf "$DIR/data"
  rm -f "$DIR/url" "$DIR/socketdir" "$DIR/paused"
}

# Starts the server on the existing DIR/data.
launch() {
  local socket_dir
  socket_dir=$(cat "$DIR/socketdir")
  make_owned_dir "$socket_dir"
  # Postgres refuses a lock file whose process is alive; one of a killed
  # server is stale.
  if [ -f "$socket_dir/.s.PGSQL.$PORT.lock" ] && ! ready "$socket_dir"; then
    rm -f "$socket_dir/.s.PGSQL.$PORT" "$socket_dir/.s.PGSQL.$PORT.lock"
  fi
  if ! as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" -l "$DIR/postgres.log" -w -t 60 start >/dev/null; then
    tail -n 30 "$DIR/postgres.log" >&2 || true
    die "the server on $DIR did not start (log: $DIR/postgres.log)"
  fi
  local tries=0
  until ready "$socket_dir"; do
    tries=$((tries + 1))
    [ $tries -lt 120 ] || die "the server on $DIR does not accept connections on $socket_dir"
    sleep 0.5
  done
  rm -f "$DIR/paused"
  url "$socket_dir" >"$DIR/url"
  cat "$DIR/url"
}

start() {
  if running; then
    cat "$DIR/url"
    return 0
  fi
  # A DIR of a server that was killed, or of one that is half started.
  if [ -f "$DIR/data/postmaster.pid" ]; then
    as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" stop -m immediate -w -t 30 >/dev/null 2>&1 || true
  fi
  clean
  make_owned_dir "$DIR"
  choose_socket_dir "${1:-}" >"$DIR/socketdir"
  if ! as_server_user "$BINDIR/initdb" -D "$DIR/data" -U postgres --auth=trust \
    --encoding=UTF8 --locale=C.UTF-8 >"$DIR/initdb.log" 2>&1; then
    tail -n 30 "$DIR/initdb.log" >&2
    die "initdb failed (log: $DIR/initdb.log)"
  fi
  # Small and quick, but durable: fsync stays on, as in production.
  cat >>"$DIR/data/postgresql.conf" <<EOF

# pg-server.sh: a test server on a Unix socket only
listen_addresses = ''
unix_socket_directories = '$(cat "$DIR/socketdir")'
port = $PORT
max_connections = 200
shared_buffers = 16MB
fsync = on
synchronous_commit = on
max_wal_size = 256MB
log_min_messages = warning
log_min_error_statement = error
EOF
  launch
}

stop() {
  if [ -f "$DIR/data/postmaster.pid" ]; then
    as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" stop -m fast -w -t 60 >/dev/null 2>&1 ||
      as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" stop -m immediate -w -t 30 >/dev/null 2>&1 || true
  fi
  clean
  # A server kept outside DIR (see LINK above): its folder and the link go too.
  if [ -n "$LINK" ]; then
    rm -rf "$DIR"
    rm -f "$LINK"
  fi
}

pause() {
  [ -d "$DIR/data" ] || die "no server on $DIR"
  as_server_user "$BINDIR/pg_ctl" -D "$DIR/data" stop -m fast -w -t 60 >/dev/null
  touch "$DIR/paused"
}

resume() {
  if [ ! -d "$DIR/data" ] || [ ! -f "$DIR/socketdir" ]; then die "no server on $DIR (start it)"; fi
  if running; then
    cat "$DIR/url"
    return 0
  fi
  launch
}

[ $# -ge 2 ] || usage
cmd=$1
DIR=$2
case "$DIR" in /*) ;; *) DIR=$(pwd)/$DIR ;; esac
DIR=${DIR%/}
BINDIR=$(find_bindir)
RUN_USER=$(run_user)
RUNUSER=$(PATH=$PATH:/usr/sbin:/sbin command -v runuser || true)
[ -z "$RUN_USER" ] || [ -n "$RUNUSER" ] || die "runuser (util-linux) is needed to run the server as $RUN_USER"

# The server's user must be able to reach DIR. Under a directory that only
# root may enter (a build tree in a `mktemp -d` folder, say), DIR becomes a
# link to a new /tmp/deform-pg-data.XXXXXX, where the server's files live.
LINK=
if [ -n "$RUN_USER" ] && ! as_server_user test -x "$(dirname "$DIR")"; then
  if [ -L "$DIR" ] && [ -d "$(readlink "$DIR")" ]; then
    LINK=$DIR
    DIR=$(readlink "$DIR")
  elif [ "$cmd" = start ]; then
    rm -rf "$DIR"
    mkdir -p "$(dirname "$DIR")"
    LINK=$DIR
    DIR=$(mktemp -d /tmp/deform-pg-data.XXXXXX)
    ln -s "$DIR" "$LINK"
  fi
fi

case "$cmd" in
  start) start "${3:-}" ;;
  stop) stop ;;
  restart) pause && resume ;;
  pause) pause ;;
  resume) resume ;;
  url) [ -f "$DIR/url" ] || die "no server on $DIR"; cat "$DIR/url" ;;
  *) usage ;;
esac
