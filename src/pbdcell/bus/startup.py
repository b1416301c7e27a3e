"""How every service's main() starts, before the bus: options, settings, the state it keeps.

A service that cannot start says why on one line of stderr, named (`pbdcell planner: ...`), and
exits with a code that tells its supervisor what to do: 2 for a setting that cannot be used,
EXIT_STATE_UNUSABLE (73) for a state directory that no restart can fix (`pbdcell up` and the
compose file do not restart on it; docs/services.md). Never a traceback. The services raise
StartupError where they find the problem; `service_main` turns it into that line and code, so a
new service gets the same behaviour by writing two lines.
"""
from __future__ import annotations

import argparse
import functools
import sys
from typing import Callable, TypeVar

from pbdcell.bus.config import BusConfig, ConfigError, ServiceSettings, add_setting_flags, load_bus_config, settings_from_args
from pbdcell.errors import PbdError
from pbdcell.storage.database import EXIT_STATE_UNUSABLE, StateDirError

EXIT_BAD_SETTING = 2
S = TypeVar("S", bound=ServiceSettings)
T = TypeVar("T")


class StartupError(PbdError):
    """What keeps a service from starting, and the exit code that says so."""

    def __init__(self, message: str, exit_code: int = EXIT_BAD_SETTING) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def service_main(name: str) -> Callable[[Callable[[list[str]], int]], Callable[[list[str]], int]]:
    """Decorate a service's `main(argv) -> exit code`: a StartupError becomes its one line and code."""
    def decorate(main: Callable[[list[str]], int]) -> Callable[[list[str]], int]:
        @functools.wraps(main)
        def run(argv: list[str]) -> int:
            try:
                return main(argv)
            except StartupError as error:
                print(f"pbdcell {name}: {error}", file=sys.stderr)
                return error.exit_code
        return run
    return decorate


def service_settings(name: str, cls: type[S], argv: list[str], *, description: str | None = None,
                     parser: argparse.ArgumentParser | None = None) -> tuple[S, BusConfig, dict]:
    """The service's settings (file, environment, then options) and the bus configuration, and every
    parsed option (for the ones that are not settings); `parser` may carry options of its own."""
    parser = parser or argparse.ArgumentParser(prog=f"pbdcell {name}", description=description)
    add_setting_flags(parser, cls)
    args = vars(parser.parse_args(argv))
    try:
        return settings_from_args(cls, name, args), load_bus_config(), args
    except ConfigError as error:
        raise StartupError(str(error)) from None


def open_state(opener: Callable[..., T], *args) -> T:
    """`opener(*args)`: a service's store, its database opened; an unusable state directory is a
    StartupError with EXIT_STATE_UNUSABLE (naming the path and the reason)."""
    try:
        return opener(*args)
    except StateDirError as error:
        raise StartupError(str(error), EXIT_STATE_UNUSABLE) from None
