# One image for every pbdcell service (the command names the service), plus a `router`
# target running `pbdcell router` for sites where the official eclipse/zenoh image cannot
# be pulled. Online: `docker compose build` as is (python:3.11-slim, wheels from PyPI).
# Offline: docker/build-images.sh passes BASE_IMAGE=pbdcell-base:bookworm (debootstrap)
# and fills docker/wheelhouse/ with the dependencies' wheels, installed with --no-index.
# Dependencies and the project are separate layers, so a code change rebuilds only the latter.
ARG BASE_IMAGE=python:3.11-slim

FROM ${BASE_IMAGE} AS deps
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1
# docker/constraints.txt pins every version (docker/lock.py): offline and online builds alike
# install exactly those, and a wheelhouse wheel of another version is an error here.
COPY docker/constraints.txt /build/constraints.txt
COPY docker/wheelhouse/ /build/wheels/
COPY pyproject.toml setup.py README.md /build/src/
RUN python3 -m venv /opt/pbdcell \
 && if ls /build/wheels/*.whl >/dev/null 2>&1; then \
        /opt/pbdcell/bin/pip install --no-index --find-links /build/wheels --constraint /build/constraints.txt \
            /build/wheels/*.whl; \
    else \
        mkdir -p /build/src/src /build/src/services \
        && for s in capture tracker calibrator planner robot-gateway ui; do mkdir -p /build/src/services/$s; done \
        && /opt/pbdcell/bin/pip install --constraint /build/constraints.txt /build/src \
        && /opt/pbdcell/bin/pip uninstall --yes pbdcell; \
    fi \
 && /opt/pbdcell/bin/python -m compileall -q /opt/pbdcell/lib

FROM deps AS project
COPY docker/project/ /build/project-wheel/
# The resident PDL2 programs: sim-robot executes them (package data through src/pbdcell/data/pdl2).
COPY pdl2/ /build/src/pdl2/
COPY src/ /build/src/src/
COPY services/ /build/src/services/
# Offline: the project's wheel built by build-images.sh. Online: built here.
# Offline the build backend (setuptools) comes from the wheelhouse, already in the venv.
RUN if ls /build/project-wheel/pbdcell-*.whl >/dev/null 2>&1; then \
        /opt/pbdcell/bin/pip install --no-deps --no-index --prefix /build/project /build/project-wheel/pbdcell-*.whl; \
    else \
        if ls /build/wheels/*.whl >/dev/null 2>&1; then isolation=--no-build-isolation; else isolation=; fi \
        && { /opt/pbdcell/bin/pip install --no-deps --no-index $isolation --prefix /build/project /build/src \
             || PIP_CONSTRAINT=/build/constraints.txt /opt/pbdcell/bin/pip install --no-deps --prefix /build/project /build/src; }; \
    fi \
 && /opt/pbdcell/bin/python -m compileall -q -d /opt/pbdcell /build/project/lib

# The dependencies' venv as the services run it: without the installers (pip, setuptools and
# wheel are build tools; nothing at run time installs anything). Its own stage, so the large
# dependency layer stays cached apart from the project layer.
FROM deps AS runtime-deps
RUN /opt/pbdcell/bin/python -m pip uninstall --yes --quiet pip setuptools wheel \
 && rm -f /opt/pbdcell/bin/pip*

FROM ${BASE_IMAGE} AS app
ENV PATH=/opt/pbdcell/bin:$PATH PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 \
    MPLCONFIGDIR=/tmp/matplotlib
# Service state lives in named volumes mounted under /var/lib/pbdcell (owned by the
# service user, so a fresh volume is writable); nothing secret is in the image.
# The base images ship their standard library without bytecode (debootstrap's is slimmed of it,
# python:3.11-slim deletes it) and the services run read-only without writing any, so every
# start compiled the stdlib modules it imports again (import CPU in the container: capture 0.77 s,
# tracker 0.74 s, simulated Motive 1.2 s; with the stdlib compiled 0.45, 0.35, 0.81 s; nine
# services start at once on a restart). Compiled once here instead (13 MB).
RUN python3 -m compileall -q -j 0 "$(python3 -c 'import sysconfig; print(sysconfig.get_path("stdlib"))')" \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/pbdcell --shell /usr/sbin/nologin pbdcell \
 && mkdir -p /var/lib/pbdcell/tracker /var/lib/pbdcell/calibrator /var/lib/pbdcell/planner /var/lib/pbdcell/robot-gateway \
             /var/lib/pbdcell/ui /var/lib/pbdcell/controller \
 && chown -R pbdcell:pbdcell /var/lib/pbdcell
COPY --from=runtime-deps /opt/pbdcell /opt/pbdcell
COPY --from=project /build/project/ /opt/pbdcell/
USER pbdcell
WORKDIR /var/lib/pbdcell
ENTRYPOINT ["pbdcell"]
CMD ["--help"]

FROM app AS router
# Same arguments as the official image's zenohd: `-c /etc/zenoh/cell-router.json5`.
EXPOSE 7447/tcp
ENTRYPOINT ["pbdcell", "router"]
CMD ["-c", "/etc/zenoh/cell-router.json5"]
