"""Configuration of the bus and of each service: one typed layer, from file, environment and options.

Precedence, lowest first: the field defaults, the TOML file named by `PBD_CONFIG`
(tables `[bus]` and `[<service>]`), environment variables, then command-line
options. Environment names: `PBD_CELL_ID`, `PBD_ZENOH_CONNECT` (comma-separated
endpoints), `PBD_ZENOH_USER`, `PBD_ZENOH_PASSWORD` or `PBD_ZENOH_PASSWORD_FILE` (a
secret mounted as a file), `PBD_ZENOH_CONFIG` (a full Zenoh JSON5 file, applied
first), and `PBD_<SERVICE>_<FIELD>` for service fields (lists comma-separated).

A service's settings are a `ServiceSettings` (pydantic-settings) whose field types
carry the ranges (`Port`, `PositiveFloat`, ...). Every value is checked where it
comes from, so a bad one is a one-line `ConfigError` naming the key and its source
(file and table, environment variable or option); the options of a service are
generated from its fields (`add_setting_flags`).
"""
from __future__ import annotations

import argparse
import json
import os
import tomllib
import types
import typing
from dataclasses import field
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError
from pydantic_settings import BaseSettings, EnvSettingsSource, NoDecode, SettingsConfigDict
from pydantic_settings.sources.utils import parse_env_vars

from pbdcell.bus.contract import check_cell_id
from pbdcell.errors import PbdError


class ConfigError(PbdError):
    """A configuration value that cannot be used."""


# -- field types: the ranges every source is held to ---------------------------------------------

def _comma_list(value: Any) -> Any:
    """`"1, 2, 3"` (environment, option) as a list; lists (TOML) unchanged."""
    if isinstance(value, str):
        return [item.strip() for item in value.split(",") if item.strip()]
    return value


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
PositiveInt = Annotated[int, Field(gt=0)]
NonNegativeInt = Annotated[int, Field(ge=0)]
Port = Annotated[int, Field(ge=1, le=65535)]
Vector3 = Annotated[tuple[FiniteFloat, FiniteFloat, FiniteFloat], NoDecode, BeforeValidator(_comma_list)]
Pose6 = Annotated[tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat],
                  NoDecode, BeforeValidator(_comma_list)]
Counts3 = Annotated[tuple[PositiveInt, PositiveInt, PositiveInt], NoDecode, BeforeValidator(_comma_list)]


def _endpoints(value: tuple[str, ...]) -> tuple[str, ...]:
    if not value:
        raise ValueError("no Zenoh endpoint to connect to")
    for endpoint in value:
        protocol, _, address = endpoint.partition("/")
        if not (protocol.isascii() and protocol.replace("-", "").isalnum() and address) or any(
                ord(c) < 33 for c in endpoint):
            raise ValueError(f"{endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
    return value


Endpoints = Annotated[tuple[str, ...], NoDecode, BeforeValidator(_comma_list), AfterValidator(_endpoints)]
CellId = Annotated[str, AfterValidator(check_cell_id)]


def _no_control_characters(text: str) -> str:
    if any(ord(c) < 32 or ord(c) == 127 for c in text):
        raise ValueError("must not contain control characters (newline, tab, ...)")
    return text


# Free text that ends up in file names, log lines and commands: one line, printable.
Text = Annotated[str, Field(max_length=4096), BeforeValidator(lambda v: v if not isinstance(v, str)
                                                                      else _no_control_characters(v))]


class ServiceSettings(BaseSettings):
    """Base of every service's settings: frozen, typed, unknown keys refused.

    Constructing one directly only checks the values given (tests, embedding); the
    file, the environment and the options are read by `load_settings`.
    """

    model_config = SettingsConfigDict(frozen=True, extra="forbid", validate_default=True)

    @classmethod
    def settings_customise_sources(cls, settings_cls, init_settings, env_settings, dotenv_settings,
                                   file_secret_settings):
        return (init_settings,)

    def model_post_init(self, context: Any) -> None:
        # Checks across fields belong in a `@model_validator(mode="after")`; a dataclass-style
        # `__post_init__` (raising ValueError) is honoured too, so one written that way still runs.
        post_init = getattr(self, "__post_init__", None)
        if post_init is not None:
            post_init()


# -- the bus --------------------------------------------------------------------------------------

# Clients' connect retry towards the router (zenoh_config_object): from 100 ms, doubling to 500 ms.
CONNECT_RETRY_INIT_MS, CONNECT_RETRY_MAX_MS = 100, 500


class BusConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    cell_id: CellId = "cell1"
    connect: Endpoints = ("tcp/127.0.0.1:7447",)
    user: Text | None = None
    password: str | None = None
    zenoh_config: Text | None = None
    # A frozen peer is declared gone after this lease (Zenoh's default is 10 s).
    lease_ms: Annotated[int, Field(ge=100, le=600_000)] = 3000

    def zenoh_config_object(self):
        """A Zenoh client configuration: explicit endpoints, no multicast, retrying connect."""
        import zenoh

        conf = zenoh.Config.from_file(self.zenoh_config) if self.zenoh_config else zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        # Wait for the router at start-up and keep retrying after it restarts. The period stays
        # short: a router that comes up between two attempts costs every client up to one period,
        # and after a restart of the cell the router needs a few seconds to start, by when a
        # doubling period has grown to its cap (2 s cost up to 2 s per restart). An attempt is
        # one TCP connect; a few per second per client is nothing.
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": CONNECT_RETRY_INIT_MS, "period_max_ms": CONNECT_RETRY_MAX_MS,
             "period_increase_factor": 2}))
        conf.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        if self.user:
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(self.user))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(self.password or ""))
        return conf


BUS_ENVIRONMENT = {"cell_id": "PBD_CELL_ID", "connect": "PBD_ZENOH_CONNECT", "user": "PBD_ZENOH_USER",
                   "password": "PBD_ZENOH_PASSWORD", "zenoh_config": "PBD_ZENOH_CONFIG"}


# -- checking one value where it came from ------------------------------------------------------------

@lru_cache(maxsize=None)
def _adapter(model: type[BaseModel], name: str) -> TypeAdapter:
    info = model.model_fields[name]
    return TypeAdapter(Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _problem(error: ValidationError) -> str:
    first = error.errors()[0]
    where = [str(part) for part in first["loc"] if isinstance(part, int)]
    message = first["msg"].removeprefix("Value error, ")
    if where and first["type"] == "missing":
        return f"expected more items: item {int(where[0]) + 1} is missing"
    return (f"item {int(where[0]) + 1}: " if where else "") + message


def _checked(model: type[BaseModel], name: str, value: Any, source: str, label: str) -> Any:
    try:
        return _adapter(model, name).validate_python(value)
    except ValidationError as error:
        shown = f"{label} {_shown(value)}" if label.startswith("--") else f"{label} = {_shown(value)}"
        raise ConfigError(f"{shown} ({source}): {_problem(error)}") from None


def _config_file(env: Mapping[str, str]) -> tuple[str | None, dict[str, Any]]:
    path = env.get("PBD_CONFIG")
    if not path:
        return None, {}
    try:
        return path, tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"config file {path} (PBD_CONFIG): {error.strerror or error}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"config file {path} (PBD_CONFIG) is not TOML: {error}") from None


def _file_table(env: Mapping[str, str], table: str) -> tuple[str, dict[str, Any]]:
    path, document = _config_file(env)
    values = document.get(table, {})
    if not isinstance(values, dict):
        raise ConfigError(f"config file {path}: [{table}] must be a table of settings, got {_shown(values)}")
    return f"config file {path} [{table}]", values


def _refuse_unknown(model: type[BaseModel], values: Mapping[str, Any], what: str, source: str) -> None:
    unknown = sorted(set(values) - set(model.model_fields))
    if unknown:
        raise ConfigError(f"unknown {what} setting{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} ({source}); "
                          f"known: {', '.join(model.model_fields)}")


def _build(model: type[BaseModel], values: dict[str, Any], what: str):
    """The settings object; only checks across fields can still fail here."""
    try:
        return model(**values)
    except ValidationError as error:
        raise ConfigError(f"{what} settings: {_problem(error)}") from None
    except (ValueError, TypeError, PbdError) as error:  # raised by a __post_init__
        raise ConfigError(f"{what} settings: {error}") from None


def flag_name(name: str) -> str:
    return "--" + name.replace("_", "-")


def _from_options(model: type[BaseModel], overrides: Mapping[str, Any], what: str) -> dict[str, Any]:
    unknown = sorted(set(overrides) - set(model.model_fields))
    if unknown:
        raise ConfigError(f"unknown {what} settings: {', '.join(unknown)}")
    return {name: _checked(model, name, value, "command line", flag_name(name))
            for name, value in overrides.items() if value is not None}


# -- the bus ----------------------------------------------------------------------------------------

def load_bus_config(env: Mapping[str, str] | None = None, **overrides: Any) -> BusConfig:
    env = os.environ if env is None else env
    source, table = _file_table(env, "bus")
    _refuse_unknown(BusConfig, table, "bus", source)
    values = {name: _checked(BusConfig, name, value, source, name) for name, value in table.items()}
    for name, variable in BUS_ENVIRONMENT.items():
        if variable in env:
            values[name] = _checked(BusConfig, name, env[variable], "environment", variable)
    if "PBD_ZENOH_PASSWORD_FILE" in env:
        secret = env["PBD_ZENOH_PASSWORD_FILE"]
        try:
            values["password"] = Path(secret).read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError(f"PBD_ZENOH_PASSWORD_FILE = {_shown(secret)} (environment): cannot read it: "
                              f"{getattr(error, 'strerror', None) or error}") from None
    values.update(_from_options(BusConfig, overrides, "bus"))
    return _build(BusConfig, values, "bus")


# -- a service ------------------------------------------------------------------------------------

class _GivenEnvironment(EnvSettingsSource):
    """pydantic-settings' environment lookup (prefix, names) over a given mapping, not only os.environ."""

    def __init__(self, settings_cls: type[BaseSettings], env: Mapping[str, str], prefix: str) -> None:
        self._given = env
        super().__init__(settings_cls, case_sensitive=False, env_prefix=prefix)

    def _load_env_vars(self) -> Mapping[str, str | None]:
        return parse_env_vars(self._given, False, False, None)


def env_prefix(service: str) -> str:
    return "PBD_" + service.upper().replace("-", "_") + "_"


def load_settings(cls: type[ServiceSettings], service: str, env: Mapping[str, str] | None = None, **overrides: Any):
    """A service's settings from defaults, file, environment and options (`overrides`, None = not given)."""
    env = os.environ if env is None else env
    source, table = _file_table(env, service)
    _refuse_unknown(cls, table, service, source)
    values = {name: _checked(cls, name, value, source, name) for name, value in table.items()}
    prefix = env_prefix(service)
    try:
        from_env = _GivenEnvironment(cls, env, prefix)()
    except Exception as error:  # pydantic-settings' SettingsError: a value it could not even read
        raise ConfigError(f"{service} settings from the environment ({prefix}*): {error}") from None
    for name, value in from_env.items():
        if name in cls.model_fields:
            values[name] = _checked(cls, name, value, "environment", prefix + name.upper())
    values.update(_from_options(cls, overrides, service))
    return _build(cls, values, service)


# -- argparse types for tools without a settings class: the same types, the same checks --------------

def argument_type(annotation: Any, name: str | None = None):
    """An argparse `type=` that checks text against a field type (`Port`, `PositiveFloat`, ...)."""
    adapter = TypeAdapter(annotation)

    def parse(text: str):
        try:
            return adapter.validate_python(text)
        except ValidationError as error:
            raise argparse.ArgumentTypeError(f"{_shown(text)}: {_problem(error)}") from None
    parse.__name__ = name or getattr(annotation, "__name__", "value")
    return parse


PortOrZero = Annotated[int, Field(ge=0, le=65535)]   # 0: the system picks a free port
RateHz = Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)]
SpeedFactor = Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)]
port_argument = argument_type(Port, "port")
port_or_zero_argument = argument_type(PortOrZero, "port")
count_argument = argument_type(NonNegativeInt, "count")
rate_argument = argument_type(RateHz, "rate")
speed_factor_argument = argument_type(SpeedFactor, "factor")
positive_argument = argument_type(PositiveFloat, "number")


# -- options generated from the fields --------------------------------------------------------------

def _choices(annotation: Any) -> list[str] | None:
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is Literal:
        return [str(a) for a in typing.get_args(annotation)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        return _choices(args[0])
    return None


def _is_bool(annotation: Any) -> bool:
    return annotation is bool or (typing.get_origin(annotation) in (typing.Union, types.UnionType)
                                  and [a for a in typing.get_args(annotation) if a is not type(None)] == [bool])


def _metavar(info) -> str | None:
    args = typing.get_args(info.annotation)
    if typing.get_origin(info.annotation) is tuple:
        return ",".join("XYZAER"[:len(args)]) if Ellipsis not in args else "A,B,..."
    return None


def setting_flags(cls: type[BaseModel]) -> list[str]:
    """Fields given as options: all but secrets (`json_schema_extra={"flag": False}`)."""
    return [name for name, info in cls.model_fields.items()
            if not (isinstance(info.json_schema_extra, dict) and info.json_schema_extra.get("flag") is False)]


def add_setting_flags(parser: argparse.ArgumentParser, cls: type[BaseModel]) -> None:
    """One option per field (`--tcp-port` for `tcp_port`), raw text checked later like the file and environment."""
    for name in setting_flags(cls):
        info = cls.model_fields[name]
        default = info.get_default(call_default_factory=True)
        help_ = (info.description or "") + (f" (default {default!r})" if default not in (None, "") else "")
        if _is_bool(info.annotation):
            parser.add_argument(flag_name(name), dest=name, action=argparse.BooleanOptionalAction, default=None,
                                help=help_)
        else:
            parser.add_argument(flag_name(name), dest=name, default=None, choices=_choices(info.annotation),
                                metavar=_metavar(info), help=help_)


def settings_from_args(cls: type[ServiceSettings], service: str, args: Mapping[str, Any],
                       env: Mapping[str, str] | None = None) -> ServiceSettings:
    """The settings, with the parsed options that are fields of `cls` as the top layer."""
    return load_settings(cls, service, env, **{k: v for k, v in args.items() if k in cls.model_fields})


__all__ = ["BusConfig", "ConfigError", "ServiceSettings", "load_bus_config", "load_settings", "add_setting_flags",
           "settings_from_args", "argument_type", "port_argument", "port_or_zero_argument", "count_argument",
           "rate_argument", "speed_factor_argument", "positive_argument", "env_prefix", "field", "FiniteFloat", "PositiveFloat", "NonNegativeFloat",
           "PositiveInt", "NonNegativeInt", "Port", "Vector3", "Pose6", "Counts3", "Text"]


# -- documentation ----------------------------------------------------------------------------------

def _constraint_text(info) -> str:
    """The type and range of a field, as docs/services.md shows it."""
    bounds: dict[str, float] = {}
    for item in info.metadata:
        for attribute in ("ge", "gt", "le", "lt"):
            if getattr(item, attribute, None) is not None:
                bounds[attribute] = getattr(item, attribute)
    low = bounds.get("ge", bounds.get("gt"))
    high = bounds.get("le", bounds.get("lt"))
    if low is not None and high is not None and "gt" not in bounds and "lt" not in bounds:
        parts = [f"{low:g}..{high:g}"]
    else:
        parts = [f"{sign} {bounds[a]:g}" for a, sign in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<"))
                 if a in bounds]
    choices = _choices(info.annotation)
    if choices:
        return " \\| ".join(choices)
    if _is_bool(info.annotation):
        return "bool"
    if typing.get_origin(info.annotation) is tuple:
        args = typing.get_args(info.annotation)
        return f"{len(args)} numbers" if Ellipsis not in args else "list"
    kind = {int: "int", float: "number", str: "text"}.get(info.annotation, "text")
    return " ".join([kind, *parts])


def settings_table(cls: type[BaseModel], service: str) -> str:
    """Markdown table of a service's settings: name, default, type and range, variable, option, meaning."""
    rows = ["| setting | default | type | environment | option | what |", "|---|---|---|---|---|---|"]
    flags = set(setting_flags(cls))
    for name, info in cls.model_fields.items():
        default = info.get_default(call_default_factory=True)
        shown = "none" if default is None else (",".join(f"{v:g}" for v in default) if isinstance(default, tuple)
                                                else f"{default!r}" if isinstance(default, str) else f"{default}")
        option = f"`{flag_name(name)}`" if name in flags else ""
        rows.append(f"| `{name}` | {shown} | {_constraint_text(info)} | `{env_prefix(service)}{name.upper()}` | "
                    f"{option} | {(info.description or '').replace('|', '/')} |")
    return "\n".join(rows)
