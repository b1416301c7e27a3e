"""Operator accounts: salted scrypt hashes, the accounts file, sessions that expire."""
import json

import pytest

from pbdcell_ui.accounts import Account, AccountsError, Sessions, hash_password, may, parse_accounts, verify_password
from tests.conftest import ManualClock


def test_hash_verifies_only_its_password_and_is_salted():
    stored = hash_password("correct horse")
    assert verify_password("correct horse", stored)
    assert not verify_password("correct hors", stored)
    assert hash_password("correct horse") != stored  # a fresh salt every time
    assert "correct horse" not in stored


def test_malformed_hash_is_a_clear_error():
    with pytest.raises(AccountsError, match="hash-password"):
        verify_password("x", "md5$abc")


def test_accounts_from_toml_and_json():
    stored = hash_password("pw")
    toml = f'[accounts.alice]\npassword = "{stored}"\n'
    assert parse_accounts(toml) == {"alice": Account(stored, "run")}  # no role: run, as before roles
    document = json.dumps({"accounts": {"bob": {"password": stored, "role": "teach"}}})
    assert parse_accounts(document, suffix=".json") == {"bob": Account(stored, "teach")}


def test_a_teach_role_may_teach_but_not_run_and_run_may_both():
    assert may("teach", "teach") and may("run", "teach") and may("run", "run")
    assert not may("teach", "run")


@pytest.mark.parametrize("text, problem", [
    ("[accounts.alice]\npassword = 'plain text'\n", "scrypt"),
    ("[people]\n", "table 'accounts'"),
    ("accounts = [", "accounts file"),
    (f"[accounts.alice]\npassword = '{hash_password('pw')}'\nrole = 'admin'\n", "role 'admin'; roles are teach, run"),
])
def test_bad_accounts_files_say_what_is_wrong(text, problem):
    with pytest.raises(AccountsError, match=problem):
        parse_accounts(text)


def test_sessions_log_in_and_expire():
    clock = ManualClock()
    sessions = Sessions({"alice": Account(hash_password("pw"), "teach")}, ttl_s=60.0, clock=clock)
    assert sessions.login("alice", "wrong") is None
    assert sessions.login("mallory", "pw") is None
    session_id, session = sessions.login("alice", "pw")
    assert sessions.get(session_id).operator == "alice" and session.role == "teach"
    assert session.csrf_token and session.csrf_token != session_id
    clock.now += 59.0
    assert sessions.get(session_id) is not None
    clock.now += 2.0
    assert sessions.get(session_id) is None
    assert sessions.get(None) is None and sessions.get("forged") is None


def test_logout_ends_the_session():
    sessions = Sessions({"alice": Account(hash_password("pw"))}, ttl_s=60.0, clock=ManualClock())
    session_id, _ = sessions.login("alice", "pw")
    sessions.logout(session_id)
    assert sessions.get(session_id) is None

