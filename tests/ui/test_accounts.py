"""Operator accounts: salted scrypt hashes, the accounts file, sessions that expire."""
import json

import pytest

from pbdcell_ui.accounts import AccountsError, Sessions, hash_password, parse_accounts, verify_password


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
    assert parse_accounts(toml) == {"alice": stored}
    document = json.dumps({"accounts": {"bob": {"password": stored}}})
    assert parse_accounts(document, suffix=".json") == {"bob": stored}


@pytest.mark.parametrize("text, problem", [
    ("[accounts.alice]\npassword = 'plain text'\n", "scrypt"),
    ("[people]\n", "table 'accounts'"),
    ("accounts = [", "accounts file"),
])
def test_bad_accounts_files_say_what_is_wrong(text, problem):
    with pytest.raises(AccountsError, match=problem):
        parse_accounts(text)


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def test_sessions_log_in_and_expire():
    clock = Clock()
    sessions = Sessions({"alice": hash_password("pw")}, ttl_s=60.0, clock=clock)
    assert sessions.login("alice", "wrong") is None
    assert sessions.login("mallory", "pw") is None
    session_id, session = sessions.login("alice", "pw")
    assert sessions.get(session_id).operator == "alice"
    assert session.csrf_token and session.csrf_token != session_id
    clock.now += 59.0
    assert sessions.get(session_id) is not None
    clock.now += 2.0
    assert sessions.get(session_id) is None
    assert sessions.get(None) is None and sessions.get("forged") is None


def test_logout_ends_the_session():
    sessions = Sessions({"alice": hash_password("pw")}, ttl_s=60.0, clock=Clock())
    session_id, _ = sessions.login("alice", "pw")
    sessions.logout(session_id)
    assert sessions.get(session_id) is None

