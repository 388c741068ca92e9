# syntax=docker/dockerfile:1
#
# rotation-service: a static binary in an empty (scratch) image.
#
#   docker build -t rotation-service .
#   docker run --rm -p 8080:8080 rotation-service
#
# Configuration is by ROTSVC_* environment variables (see src/config.rs), e.g.
#   -e ROTSVC_LOG_FORMAT=json -e ROTSVC_BODY_LIMIT=268435456
#
# The runtime stage has no shell, no libc and no package manager: the health check is run by the
# binary itself (`rotation-service healthcheck`, which GETs http://127.0.0.1:$PORT/healthz).

ARG RUST_IMAGE=rust:1.95-slim-bookworm

# ---------------------------------------------------------------------------------------------
FROM ${RUST_IMAGE} AS builder

# glibc linked statically (crt-static): the binary needs nothing from the runtime image. The
# service resolves no host names (it binds and checks health on numeric addresses), so glibc's
# NSS caveat for static binaries does not apply.
ENV RUSTFLAGS="-C target-feature=+crt-static" \
    CARGO_TERM_COLOR=never \
    CARGO_INCREMENTAL=0

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# jemalloc (the service's allocator, built from source by tikv-jemalloc-sys) needs make, which
# the slim image lacks.
RUN apt-get update \
    && apt-get install -y --no-install-recommends make=4.3-4.1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /src

# Only what `cargo build --release` reads: the manifest, the lock file and the sources (see
# .dockerignore, an allow-list).
COPY Cargo.toml Cargo.lock ./
COPY src ./src

# Registry and target dir are BuildKit cache mounts, so the binary is copied out in the same step.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --target x86_64-unknown-linux-gnu \
    && install -D -m 0755 target/x86_64-unknown-linux-gnu/release/rotation-service /out/rotation-service \
    && strip --strip-all /out/rotation-service \
    && if readelf -d /out/rotation-service | grep NEEDED >/dev/null \
        || readelf -l /out/rotation-service | grep INTERP >/dev/null; then \
        echo "rotation-service is not a static binary" >&2; exit 1; \
    fi

# ---------------------------------------------------------------------------------------------
FROM scratch AS runtime

LABEL org.opencontainers.image.title="rotation-service" \
      org.opencontainers.image.description="HTTP JSON service for 3D-rotation geometry" \
      org.opencontainers.image.licenses="MIT OR Apache-2.0"

# Owned by root and not writable by the service user.
COPY --from=builder /out/rotation-service /rotation-service

# Numeric user and group (65532 = "nonroot" by convention): scratch has no /etc/passwd.
USER 65532:65532

ENV ROTSVC_BIND=0.0.0.0:8080 \
    ROTSVC_LOG_FORMAT=json

EXPOSE 8080

HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
    CMD ["/rotation-service", "healthcheck"]

# SIGTERM (docker stop, Kubernetes) makes the service flip /readyz to 503, stop accepting and
# finish in-flight requests within ROTSVC_SHUTDOWN_GRACE seconds (default 30): allow more than
# that with `docker stop -t 35`.
STOPSIGNAL SIGTERM

ENTRYPOINT ["/rotation-service"]
