"""Real faulty file systems for the storage fault tests: a tiny tmpfs (fills up), a read-only one.

Mounting needs root (CAP_SYS_ADMIN); without it the tests that need a mount skip, and the
read-only cases fall back to a directory without write permission (which root ignores).
"""
from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path

import pytest


def _mount(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["mount", *args], capture_output=True, text=True)


@contextlib.contextmanager
def _tmpfs_mount(path: Path, size: str):
    """Mount a tmpfs of `size` at `path` and yield None, or yield why it could not be mounted."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        result = _mount("-t", "tmpfs", "-o", f"size={size},mode=0777", "tmpfs", str(path))
        reason = None if result.returncode == 0 else f"cannot mount a tmpfs here: {result.stderr.strip()}"
    except FileNotFoundError:
        reason = "no mount command"
    try:
        yield reason
    finally:
        if reason is None:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


@contextlib.contextmanager
def tmpfs(path: Path, size: str):
    """A tmpfs of `size` at `path` (skip if this process may not mount)."""
    with _tmpfs_mount(path, size) as reason:
        if reason is not None:
            pytest.skip(reason)
        yield path


@contextlib.contextmanager
def tmpfs_if_possible(path: Path, size: str):
    """(path, mounted): a tmpfs of `size` at `path` where this process may mount one, else the plain
    directory (for fixtures whose other tests must run either way)."""
    with _tmpfs_mount(path, size) as reason:
        yield path, reason is None


def remount_read_only(path: Path) -> None:
    result = _mount("-o", "remount,ro", str(path))
    assert result.returncode == 0, result.stderr


@contextlib.contextmanager
def read_only_dir(path: Path, prepare=None):
    """A directory nobody may write, after `prepare(path)` has put files in it."""
    if os.geteuid() != 0:
        path.mkdir(parents=True, exist_ok=True)
        if prepare:
            prepare(path)
        path.chmod(0o555)
        try:
            yield path
        finally:
            path.chmod(0o755)
        return
    with tmpfs(path, "4m"):
        if prepare:
            prepare(path)
        remount_read_only(path)
        yield path


def fill(directory: Path) -> Path:
    """Write a file until the file system is full; returns it (delete it to free the space)."""
    filler = directory / "filler.bin"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    try:
        for size in (1 << 16, 512):  # big blocks, then the last bytes
            while True:
                try:
                    os.write(fd, b"\0" * size)
                except OSError:
                    break
    finally:
        os.close(fd)
    return filler
