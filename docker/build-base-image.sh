#!/usr/bin/env bash
# Build the offline base image `pbdcell-base:bookworm` from Debian's own packages:
# debootstrap of bookworm (minbase + python3) into a folder, then `docker import`.
# The package mirror is read at run time from the machine's apt configuration, so the
# image is built from the same mirror (or snapshot) the host uses. Cached: an existing
# image is kept, and the root filesystem tarball is kept under the cache directory, so
# only the first run pays for debootstrap.
#
#   docker/build-base-image.sh [--force]
#   env: PBD_DOCKER_CACHE (default ~/.cache/pbdcell-docker), PBD_BASE_IMAGE (tag),
#        PBD_DEBIAN_MIRROR (overrides the apt configuration)
set -euo pipefail

SUITE=bookworm
IMAGE=${PBD_BASE_IMAGE:-pbdcell-base:$SUITE}
CACHE=${PBD_DOCKER_CACHE:-$HOME/.cache/pbdcell-docker}
TARBALL=$CACHE/$SUITE-rootfs.tar
# Debian's python3 of bookworm is 3.11, the project's version; python3-venv brings pip (ensurepip).
PACKAGES=python3,python3-venv,ca-certificates

force=false
[ "${1:-}" = "--force" ] && force=true

log() { echo "[base-image] $*" >&2; }

# The first main-archive URI of the host's apt configuration (deb822 or one-line format).
host_mirror() {
    local file
    for file in /etc/apt/sources.list.d/*.sources; do
        [ -f "$file" ] || continue
        # deb822: take the URIs of a stanza whose Suites include the release itself.
        awk -v suite="$SUITE" '
            /^[[:space:]]*$/ { if (uri != "" && hit) { print uri; exit } uri = ""; hit = 0; next }
            /^URIs:/   { uri = $2 }
            /^Suites:/ { for (i = 2; i <= NF; i++) if ($i == suite) hit = 1 }
            END        { if (uri != "" && hit) print uri }
        ' "$file" | head -n 1
    done | head -n 1
    for file in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
        [ -f "$file" ] || continue
        awk -v suite="$SUITE" '$1 == "deb" { for (i = 2; i <= NF; i++) if ($i == suite) { u = $(i - 1); if (u ~ /^\[/) u = $(i - 2); print u; exit } }' "$file"
    done | head -n 1
}

if ! $force && docker image inspect "$IMAGE" >/dev/null 2>&1; then
    log "$IMAGE is present; nothing to do"
    exit 0
fi

mkdir -p "$CACHE"
if $force || [ ! -s "$TARBALL" ]; then
    command -v debootstrap >/dev/null || { log "debootstrap is missing: apt-get install debootstrap"; exit 1; }
    mirror=${PBD_DEBIAN_MIRROR:-$(host_mirror)}
    [ -n "$mirror" ] || { log "no $SUITE mirror in /etc/apt; set PBD_DEBIAN_MIRROR"; exit 1; }
    log "debootstrap $SUITE from $mirror (packages: $PACKAGES)"
    rootfs=$(mktemp -d "$CACHE/rootfs.XXXXXX")
    trap 'rm -rf "$rootfs"' EXIT
    debootstrap --variant=minbase --include="$PACKAGES" "$SUITE" "$rootfs" "$mirror" >&2
    # Slim it: no package lists, caches, docs, man pages or locales in the image.
    rm -rf "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/cache/apt/* "$rootfs"/var/cache/debconf/*-old \
           "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/* \
           "$rootfs"/var/log/*.log "$rootfs"/var/log/apt/* "$rootfs"/tmp/*
    find "$rootfs"/usr/share/locale -mindepth 1 -maxdepth 1 ! -name 'locale.alias' -exec rm -rf {} +
    find "$rootfs"/usr/lib/python3* -name '__pycache__' -type d -prune -exec rm -rf {} +
    tar --numeric-owner -C "$rootfs" -cf "$TARBALL.part" .
    mv "$TARBALL.part" "$TARBALL"
    rm -rf "$rootfs"
    trap - EXIT
fi

log "docker import $TARBALL as $IMAGE"
docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'ENV LANG=C.UTF-8' \
    --change 'CMD ["/bin/bash"]' \
    --message "debootstrap $SUITE minbase + $PACKAGES" \
    "$TARBALL" "$IMAGE" >/dev/null
log "built $IMAGE ($(docker image inspect -f '{{.Size}}' "$IMAGE") bytes)"
