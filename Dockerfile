# deform-server on Debian 12, built by the same script the README uses.
#   podman build --format docker -t deform .     (or: docker build -t deform .)
#   podman run --rm -p 8080:8080 -v deform-data:/data deform
# scripts/container-test.sh builds this image and tests it for real.
FROM debian:bookworm-slim AS build
WORKDIR /src
# What the base image already holds, byte for byte: those shared objects are
# in the run stage too (the same base), so they are not copied again.
RUN find / -xdev -type f -name '*.so*' -exec sha256sum {} + | sort >/base-libs.sha256
# The packages come from the install script alone, before the sources, so an
# edit to the sources does not download them again; ccache keeps the
# compiler's results in a build cache mount, so a rebuild after an edit
# compiles only what the edit changed.
COPY scripts/deform.sh scripts/deform.sh
RUN scripts/deform.sh install \
 && rm -rf /var/lib/apt/lists/*
# The script builds through ccache (installed with the rest); the
# sloppiness lets it cache the files built with a precompiled header.
# CCACHE_DIR may name another cache, bound in for the build:
# scripts/container-test.sh lends the host's, which its own build filled.
ARG CCACHE_DIR=/root/.cache/ccache
ENV CCACHE_DIR=$CCACHE_DIR CCACHE_BASEDIR=/src \
    CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
COPY . .
RUN --mount=type=cache,id=deform-ccache,target=/root/.cache/ccache \
    ccache --zero-stats \
 && BUILD_DIR=/src/build CMAKE_ARGS="-DDEFORM_BUILD_TESTS=OFF -DDEFORM_BUILD_BENCH=OFF" \
      scripts/deform.sh build deform-server \
 && ccache --show-stats
# The run stage's files, gathered under /stage: the server and curl (for the
# health check), every shared object they load that the base lacks (the ldd
# closure: OpenImageIO decodes PNG, JPEG, GIF, BMP, WebP and TIFF with its
# built-in plugins and opens no other library at run time), and the Debian
# copyright file of each package those objects come from.
RUN set -eu; \
    stage=/stage; lib=$stage/usr/local/lib/deform; \
    mkdir -p "$lib" "$stage/usr/local/bin" "$stage/etc/ld.so.conf.d" "$stage/usr/share/deform"; \
    install -m 755 -s build/server/deform-server "$stage/usr/local/bin/deform-server"; \
    install -m 755 /usr/bin/curl "$stage/usr/local/bin/curl"; \
    cp -r web "$stage/usr/share/deform/web"; \
    echo /usr/local/lib/deform >"$stage/etc/ld.so.conf.d/deform.conf"; \
    ldd build/server/deform-server /usr/bin/curl | awk '$2 == "=>" && $3 ~ /^\// { print $1, $3 }' | sort -u \
      | while read -r name path; do \
          real=$(readlink -f "$path"); \
          if grep -q " $real\$" /base-libs.sha256 \
             && grep -qx "$(sha256sum "$real")" /base-libs.sha256; then continue; fi; \
          cp "$real" "$lib/$name"; \
          dpkg -S "*/$(basename "$real")" 2>/dev/null | cut -d: -f1 | tr ', ' '\n\n' | sed '/^$/d'; \
        done | sort -u >/tmp/packages; \
    while read -r pkg; do \
      if [ -f "/usr/share/doc/$pkg/copyright" ]; then \
        mkdir -p "$stage/usr/share/doc/$pkg"; cp "/usr/share/doc/$pkg/copyright" "$stage/usr/share/doc/$pkg/"; \
      fi; \
    done </tmp/packages; \
    echo "$(ls "$lib" | wc -l) shared objects ($(du -sh "$lib" | cut -f1)) from $(wc -l </tmp/packages) packages"

FROM debian:bookworm-slim
# The server, curl, and only the shared objects they load (see the build
# stage; libgmp for the CGAL mesher is among them, which makes the image
# GPL-3.0-or-later, see the README).
COPY --from=build /stage/ /
# An unprivileged user owns the data directory; the server runs as it. The
# ldd check fails the build if a library the server needs was left out.
RUN ldconfig \
 && if ldd /usr/local/bin/deform-server /usr/local/bin/curl | grep 'not found'; then exit 1; fi \
 && useradd --system --uid 10001 --home-dir /data --no-create-home --shell /usr/sbin/nologin deform \
 && mkdir -p /data \
 && chown deform:deform /data
ENV DEFORM_HOST=0.0.0.0 DEFORM_PORT=8080 DEFORM_DATA_DIR=/data DEFORM_WEB_DIR=/usr/share/deform/web
# OpenMP threads that wait sleep instead of spinning: with more request
# threads than cores, spinning waits made solves 10-40x slower. Two malloc
# arenas instead of one per thread: after 16 uploads of 2.4 MB meshes, all
# deleted, the server kept 403 MiB resident with glibc's default and
# 233 MiB with two (129 MiB at start). malloc advises huge pages for what
# it maps: the pin precomputation at 99,382 vertices took 198 ms instead of
# 326 (mostly first touches of fresh 4 KiB pages), for 1.3% more resident
# memory under the load test.
ENV OMP_WAIT_POLICY=PASSIVE MALLOC_ARENA_MAX=2 GLIBC_TUNABLES=glibc.malloc.hugetlb=1
VOLUME /data
EXPOSE 8080
USER deform
# SIGTERM (docker stop) makes the server stop accepting, finish what is in
# flight, write the sessions and exit.
STOPSIGNAL SIGTERM
# The check asks the port the server was given (DEFORM_PORT), 8080 by default.
HEALTHCHECK --interval=30s --timeout=3s --retries=3 \
  CMD curl -fsS "http://127.0.0.1:${DEFORM_PORT}/healthz" || exit 1
ENTRYPOINT ["deform-server"]
