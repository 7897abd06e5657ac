# cogniplan: the planning service (gRPC :50051, HTTP :8080) with its embedded models.
#
#   docker build -t cogniplan .
#   docker run --rm -p 50051:50051 -p 8080:8080 cogniplan
#
# The build runs scripts/fetch-onnxruntime.sh, the same set-up script that .ci/run runs before
# the tests, so CI exercises the commands this file depends on.

# ---- build stage -----------------------------------------------------------------------------
FROM rust:1.95-bookworm AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-pip \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src

# ONNX Runtime (from the PyPI wheel) into .ort/.
COPY scripts/fetch-onnxruntime.sh scripts/fetch-onnxruntime.sh
RUN bash scripts/fetch-onnxruntime.sh

# Dependency layer: build the dependencies against a stub crate, so source edits reuse it.
COPY Cargo.toml Cargo.lock build.rs ./
COPY proto proto
RUN mkdir -p src benches \
 && echo 'fn main() {}' > src/main.rs \
 && echo '' > src/lib.rs \
 && for b in core predict; do echo 'fn main() {}' > benches/$b.rs; done \
 && cargo build --release --locked \
 && rm -rf src benches

# The real build (models/ is embedded into the binary by build.rs).
COPY src src
COPY benches benches
COPY models models
RUN touch src/main.rs src/lib.rs build.rs && cargo build --release --locked --bin cogniplan

# ---- runtime stage ---------------------------------------------------------------------------
FROM debian:bookworm-slim AS runtime
RUN useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin cogniplan
COPY --from=build /src/target/release/cogniplan /usr/local/bin/cogniplan
# The binary looks for ONNX Runtime in ../lib of its own folder.
COPY --from=build /src/.ort/libonnxruntime.so.1.31.1 /usr/local/lib/libonnxruntime.so.1.31.1
USER cogniplan
ENV COGNIPLAN_GRPC=0.0.0.0:50051 \
    COGNIPLAN_HTTP=0.0.0.0:8080 \
    COGNIPLAN_LOG_FORMAT=json \
    RUST_LOG=info
EXPOSE 50051 8080
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 \
  CMD ["cogniplan", "health", "--url", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["cogniplan"]
CMD ["serve"]
