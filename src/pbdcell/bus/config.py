"""Configuration of the bus and of each service, from file and environment.

Precedence, lowest first: the dataclass defaults, the TOML file named by
`PBD_CONFIG` (tables `[bus]` and `[<service>]`), environment variables, then
command-line options. Environment names: `PBD_CELL_ID`, `PBD_ZENOH_CONNECT`
(comma-separated endpoints), `PBD_ZENOH_USER`, `PBD_ZENOH_PASSWORD` or
`PBD_ZENOH_PASSWORD_FILE` (a secret mounted as a file), `PBD_ZENOH_CONFIG` (a full
Zenoh JSON5 file, applied first), and `PBD_<SERVICE>_<FIELD>` for service fields.
"""
from __future__ import annotations

import dataclasses
import json
import os
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from pbdcell.bus.contract import check_cell_id
from pbdcell.errors import PbdError


class ConfigError(PbdError):
    """A configuration value that cannot be used."""


@dataclass(frozen=True)
class BusConfig:
    cell_id: str = "cell1"
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    user: str | None = None
    password: str | None = None
    zenoh_config: str | None = None
    # A frozen peer is declared gone after this lease (Zenoh's default is 10 s).
    lease_ms: int = 3000

    def zenoh_config_object(self):
        """A Zenoh client configuration: explicit endpoints, no multicast, retrying connect."""
        import zenoh

        conf = zenoh.Config.from_file(self.zenoh_config) if self.zenoh_config else zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        # Wait for the router at start-up and keep retrying after it restarts.
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": 250, "period_max_ms": 2000, "period_increase_factor": 2}))
        conf.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        if self.user:
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(self.user))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(self.password or ""))
        return conf


def _config_file(env: Mapping[str, str]) -> dict[str, Any]:
    path = env.get("PBD_CONFIG")
    if not path:
        return {}
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"config file {path}: {error}") from None


def load_bus_config(env: Mapping[str, str] | None = None, **overrides: Any) -> BusConfig:
    env = os.environ if env is None else env
    values: dict[str, Any] = dict(_config_file(env).get("bus", {}))
    if "PBD_CELL_ID" in env:
        values["cell_id"] = env["PBD_CELL_ID"]
    if "PBD_ZENOH_CONNECT" in env:
        values["connect"] = [e.strip() for e in env["PBD_ZENOH_CONNECT"].split(",") if e.strip()]
    if "PBD_ZENOH_USER" in env:
        values["user"] = env["PBD_ZENOH_USER"]
    if "PBD_ZENOH_PASSWORD" in env:
        values["password"] = env["PBD_ZENOH_PASSWORD"]
    if "PBD_ZENOH_PASSWORD_FILE" in env:
        try:
            values["password"] = Path(env["PBD_ZENOH_PASSWORD_FILE"]).read_text().strip()
        except OSError as error:
            raise ConfigError(f"PBD_ZENOH_PASSWORD_FILE: {error}") from None
    if "PBD_ZENOH_CONFIG" in env:
        values["zenoh_config"] = env["PBD_ZENOH_CONFIG"]
    values.update({k: v for k, v in overrides.items() if v is not None})
    if "connect" in values:
        values["connect"] = tuple(values["connect"])
    unknown = set(values) - {f.name for f in dataclasses.fields(BusConfig)}
    if unknown:
        raise ConfigError(f"unknown bus settings: {', '.join(sorted(unknown))}")
    config = BusConfig(**values)
    try:
        check_cell_id(config.cell_id)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    if not config.connect:
        raise ConfigError("no Zenoh endpoint to connect to (PBD_ZENOH_CONNECT)")
    return config


def _parse(text: str, kind: Any, name: str) -> Any:
    origin = typing.get_origin(kind)
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)) and args:
        return _parse(text, args[0], name)
    try:
        if kind is bool:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if kind in (int, float, str):
            return kind(text)
        if origin in (tuple, list):
            items = [t.strip() for t in text.split(",") if t.strip()]
            element = next((a for a in typing.get_args(kind) if a is not Ellipsis), str)
            return tuple(_parse(item, element, name) for item in items)
    except ValueError:
        raise ConfigError(f"{name}: cannot read {text!r} as {getattr(kind, '__name__', kind)}") from None
    return text


def load_settings(cls: type, service: str, env: Mapping[str, str] | None = None, **overrides: Any):
    """A service's settings dataclass from defaults, file, environment and overrides."""
    env = os.environ if env is None else env
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = dict(_config_file(env).get(service, {}))
    prefix = "PBD_" + service.upper().replace("-", "_") + "_"
    for f in dataclasses.fields(cls):
        name = prefix + f.name.upper()
        if name in env:
            values[f.name] = _parse(env[name], hints[f.name], name)
    values.update({k: v for k, v in overrides.items() if v is not None})
    unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ConfigError(f"unknown {service} settings: {', '.join(sorted(unknown))}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{service} settings: {error}") from None


__all__ = ["BusConfig", "ConfigError", "load_bus_config", "load_settings", "field"]
