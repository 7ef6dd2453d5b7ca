# The cell's image: every executable of one DDS flavour (build/<vendor>/bin) on a slim runtime.
#
#   docker build -f docker/Dockerfile --build-arg DDS=cyclonedds -t binpick:cyclonedds .
#
# Build arguments:
#   BASE  the base image of both stages (default debian:bookworm); a site with its own
#         registry or an offline mirror names its copy of Debian 12 here
#   DDS   fastdds or cyclonedds: the flavour built and shipped
# The context is the repository's root; docker/Dockerfile.dockerignore keeps build/ out of it
# (BuildKit reads it; the classic builder of docker-compose 1.29 sends build/ along, harmless
# but slow, as the build stage builds in /build, not in /src/build).
ARG BASE=debian:bookworm

FROM ${BASE} AS build
ARG DDS=fastdds
RUN case "$DDS" in fastdds | cyclonedds) ;; \
      *) echo "DDS=$DDS: expected fastdds or cyclonedds" >&2; exit 2 ;; esac
WORKDIR /src
# The build dependencies come from deploy/cell's package list, the one place that names them;
# copied alone first so that this layer survives edits of the sources.
COPY deploy/cell deploy/cell
RUN deploy/cell deps && rm -rf /var/lib/apt/lists/*
COPY . .
# The flavour's executables only (no tests: deploy/cell test runs those), then the Debian
# packages that own the shared libraries they link: the runtime stage installs exactly those.
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBINPICK_WERROR=ON \
      -DBINPICK_TESTS=OFF -DBINPICK_VENDORS="$DDS" \
    && cmake --build /build --target "${DDS}_all" \
    && strip --strip-debug /build/"$DDS"/bin/* \
    && deploy/runtime-packages /build/"$DDS"/bin > /build/runtime-packages.txt

FROM ${BASE} AS runtime
ARG DDS=fastdds
COPY --from=build /build/runtime-packages.txt /opt/binpick/runtime-packages.txt
RUN apt-get update -q \
    && xargs -a /opt/binpick/runtime-packages.txt \
         env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /build/${DDS}/bin /opt/binpick/bin
# The shipped configuration (qos.yaml, parts/, the reference cell.yaml): found from the
# executables' folder (../config). A cell folder mounted at /etc/binpick overrides any of its
# files (BINPICK_CONFIG_DIR is looked in first).
COPY config /opt/binpick/config
ENV PATH=/opt/binpick/bin:$PATH \
    BINPICK_CONFIG_DIR=/etc/binpick \
    BINPICK_DDS=${DDS}
# The cell data folder: calibration/ and parts/ of `binpick cell prepare` (mounted read-only),
# journal/ (a volume), failures/.
WORKDIR /var/lib/binpick
CMD ["binpick", "--help"]
