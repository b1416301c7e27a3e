"""`pbdcell ui` over HTTPS: a real certificate, a real TLS handshake, Secure cookies."""
import ssl
import subprocess

import httpx
import pytest

from pbdcell.bus.config import ConfigError, load_settings
from pbdcell_ui.settings import UiSettings
from tests.conftest import free_port, wait_for_port
from tests.ui.uicell import OPERATOR, PASSWORD, write_accounts


def self_signed(directory, name: str) -> tuple[str, str]:
    cert, key = directory / f"{name}-cert.pem", directory / f"{name}-key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                    "-keyout", str(key), "-out", str(cert), "-subj", "/CN=127.0.0.1",
                    "-addext", "subjectAltName=IP:127.0.0.1"], check=True, capture_output=True)
    return str(cert), str(key)


@pytest.fixture(scope="module")
def https_ui(ui_cell):
    cert, key = self_signed(ui_cell.directory, "ui")
    port = free_port()
    ui_cell.processes.start("ui-tls", "ui", "--port", str(port), "--accounts-file",
                            str(write_accounts(ui_cell.directory)), "--tls-cert-file", cert, "--tls-key-file", key)
    wait_for_port(port)
    return port, ssl.create_default_context(cafile=cert)


def test_the_ui_serves_https_with_secure_cookies_and_refuses_plain_http(https_ui):
    port, trust = https_ui
    with httpx.Client(base_url=f"https://127.0.0.1:{port}", verify=trust, timeout=15.0) as client:
        assert client.get("/api/state").status_code == 200
        reply = client.post("/api/login", json={"operator": OPERATOR, "password": PASSWORD})
        assert reply.status_code == 200, reply.text
        cookies = reply.headers.get_list("set-cookie")
        assert len(cookies) == 2 and all("; secure" in c.lower() for c in cookies), cookies
        assert client.get("/api/me").json()["operator"] == OPERATOR  # the Secure cookie comes back over TLS
    with pytest.raises(httpx.HTTPError):
        httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=5.0)
    # A client that does not trust the certificate is refused by its own TLS check.
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"https://127.0.0.1:{port}/api/state", timeout=5.0)


def test_a_certificate_without_its_key_is_a_configuration_error(ui_cell, tmp_path):
    with pytest.raises(ConfigError, match="both or neither"):
        load_settings(UiSettings, "ui", env={}, tls_cert_file="cert.pem")
    cert, _ = self_signed(tmp_path, "one")
    _, other_key = self_signed(tmp_path, "other")
    proc = ui_cell.processes.start("ui-bad-tls", "ui", "--port", str(free_port()), "--tls-cert-file", cert,
                                   "--tls-key-file", other_key)
    assert proc.wait(30) == 1
    log = (ui_cell.directory / "ui-bad-tls.log").read_text()
    assert f"TLS certificate {cert} with key {other_key}" in log, log
