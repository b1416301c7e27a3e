"""ui: the cell's web UI (FastAPI + uvicorn), a Zenoh client that serves the plant network.

    pbdcell ui [--host H] [--port P] [--accounts-file FILE] [--qualify-dir DIR]
               [--tls-cert-file PEM --tls-key-file PEM]
    pbdcell ui hash-password          # reads a password, prints the line for the accounts file

Settings: docs/ui.md (table [ui] of PBD_CONFIG, PBD_UI_* variables, then these options).
"""
from __future__ import annotations

import argparse
import getpass
import ssl
import sys

from pbdcell.bus.config import ConfigError
from pbdcell.bus.logs import setup_logging
from pbdcell.bus.startup import StartupError, service_main, service_settings
from pbdcell.errors import PbdError

from .accounts import AccountsError, hash_password, load_accounts
from .settings import UiSettings


def hash_password_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell ui hash-password",
                                     description="Print a salted scrypt hash for the accounts file.")
    parser.add_argument("--stdin", action="store_true", help="read the password from stdin (no prompt)")
    args = parser.parse_args(argv)
    password = sys.stdin.readline().rstrip("\n") if args.stdin else getpass.getpass("password: ")
    if not password:
        print("pbdcell ui hash-password: empty password", file=sys.stderr)
        return 1
    print(f'password = "{hash_password(password)}"')
    return 0


def tls_files(settings: UiSettings) -> dict:
    """uvicorn's TLS arguments, once the certificate and key are known to load together."""
    if not settings.tls:
        return {}
    try:
        ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(settings.tls_cert_file,
                                                                           settings.tls_key_file)
    except (OSError, ssl.SSLError) as error:
        raise ConfigError(f"TLS certificate {settings.tls_cert_file} with key {settings.tls_key_file}: "
                          f"{getattr(error, 'strerror', None) or error}") from None
    return {"ssl_certfile": settings.tls_cert_file, "ssl_keyfile": settings.tls_key_file}


def main(argv: list[str]) -> int:
    if argv[:1] == ["hash-password"]:
        return hash_password_main(argv[1:])
    return serve(argv)


@service_main("ui")
def serve(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="pbdcell ui", description=__doc__.splitlines()[0])
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    settings, bus, args = service_settings("ui", UiSettings, argv, parser=parser)
    try:
        accounts = load_accounts(settings.accounts_file)
        tls = tls_files(settings)
    except (ConfigError, AccountsError) as error:
        raise StartupError(str(error), 1) from None
    import uvicorn

    from .app import create_app

    log = setup_logging("ui", args["log_level"])
    if not accounts:
        log.warning("no operator accounts: the UI is watch-only", accounts_file=settings.accounts_file)
    try:
        app = create_app(settings, bus, accounts, log)
    except PbdError as error:
        raise StartupError(str(error), 1) from None
    # Open event streams would hold a graceful shutdown forever; give them two seconds.
    # log_config=None: uvicorn's own messages go through our JSON log lines too.
    # X-Forwarded-For only from the configured proxies: uvicorn's default believes loopback, and
    # a forged address would dodge (or reset) the login backoff.
    proxies = {"proxy_headers": bool(settings.trusted_proxies), "forwarded_allow_ips": settings.trusted_proxies or ""}
    config = uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning", log_config=None,
                            timeout_graceful_shutdown=2, access_log=False, **proxies, **tls)
    uvicorn.Server(config).run()
    return 0
