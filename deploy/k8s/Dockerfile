# The image the manifests in deploy/k8s/ run (frontier-explore:0.1.0): the five binaries in
# /usr/local/bin and config/ (the experiment files) in /opt/explore/config. Build from the
# repository's root:
#   docker build -f deploy/k8s/Dockerfile -t frontier-explore:0.1.0 .
FROM rust:1.85-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bins

FROM debian:bookworm-slim
COPY --from=build /src/target/release/explore /src/target/release/explore-sensor \
    /src/target/release/explore-drive /src/target/release/explore-slam \
    /src/target/release/explore-explorer /usr/local/bin/
COPY config /opt/explore/config
USER 1000
WORKDIR /data
ENTRYPOINT ["explore"]
