# deform-server on Debian 12, built by the same script the README uses.
#   docker build -t deform .
#   docker run --rm -p 8080:8080 -v deform-data:/data deform
FROM debian:bookworm-slim AS build
WORKDIR /src
COPY . .
RUN scripts/deform.sh install \
 && BUILD_DIR=/src/build CMAKE_ARGS="-DDEFORM_BUILD_TESTS=OFF -DDEFORM_BUILD_BENCH=OFF" \
      scripts/deform.sh build deform-server \
 && rm -rf /var/lib/apt/lists/*

FROM debian:bookworm-slim
# Run-time libraries only (the shared objects the server links; libgmp10 for
# the CGAL mesher, which makes the image GPL-3.0-or-later, see the README).
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libcpp-httplib0.11 libspdlog1.10 libfmt9 libcholmod3 libopenblas0-pthread libgomp1 libopenimageio2.4 \
      libgmp10 \
      curl ca-certificates \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/server/deform-server /usr/local/bin/deform-server
COPY --from=build /src/web /usr/share/deform/web
# An unprivileged user owns the data directory; the server runs as it.
RUN useradd --system --uid 10001 --home-dir /data --no-create-home --shell /usr/sbin/nologin deform \
 && mkdir -p /data \
 && chown deform:deform /data
ENV DEFORM_HOST=0.0.0.0 DEFORM_PORT=8080 DEFORM_DATA_DIR=/data DEFORM_WEB_DIR=/usr/share/deform/web
# OpenMP threads that wait sleep instead of spinning: with more request
# threads than cores, spinning waits made solves 10-40x slower.
ENV OMP_WAIT_POLICY=PASSIVE
VOLUME /data
EXPOSE 8080
USER deform
# SIGTERM (docker stop) makes the server stop accepting, finish what is in
# flight, write the sessions and exit.
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=30s --timeout=3s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["deform-server"]
