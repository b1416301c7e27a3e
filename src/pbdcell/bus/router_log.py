"""What the Zenoh router's own (Rust) log says about refused logins and access-control denials.

Zenoh 1.10 reports them only in its tracing log, at levels a router does not show by default:
- `zenoh_transport::unicast::establishment::accept` (DEBUG): "UsrPwd extension - Recv OpenSyn.
  Invalid password." / "Invalid user." (without the user or the peer's address);
- `zenoh_link_tcp::unicast` (DEBUG): "Accepted TCP connection on <local>: <peer>", logged by the
  same accept thread just before, which is how a refusal gets its peer;
- `zenoh::net::routing::interceptor::access_control` (TRACE): "<zid> on Interface(lo)+Username(capture)
  +... is unauthorized to Put (ingress) on <key>" (or "is authorized to"), a decision on a message.
  But the same lines also come, for every kind of message, when the router first caches a key's
  permissions for a session ("ACL (ingress): caching permissions for `<key>` ...", then one decision
  per kind, in that thread), whether or not such a message is ever sent: a service that declares
  its own health token gets "unauthorized to Query" on it. Those are not denials (`AclDecisions`
  drops them). A message later filtered by the cache is "Using cached result: <zid> is
  unauthorized to ...", without the subject (`AclDecisions` names its user from the zid).
`ZENOH_LOG_FILTER` enables exactly these (plus warnings); `parse_line` turns a line into an event,
`Peers` and `AclDecisions` complete or drop events from the lines before them, and `Throttle` keeps
a brute force or a misconfigured client from flooding the log.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

ZENOH_LOG_FILTER = ",".join([
    "warn",
    "zenoh_link_tcp::unicast=debug",
    "zenoh_transport::unicast::establishment::accept=debug",
    "zenoh::net::routing::interceptor::access_control=trace",
])

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_HEAD = re.compile(r"^\S+\s+(?P<level>TRACE|DEBUG|INFO|WARN|ERROR)\s+(?:(?P<thread>[\w-]+)\s+)?ThreadId\((?P<tid>\d+)\)"
                   r"\s+(?P<rest>.*)$")
_ACCEPTED = re.compile(r"Accepted TCP connection on (?P<local>\S+): (?P<peer>\S+)")
_REFUSED = re.compile(r"UsrPwd extension - Recv OpenSyn\. (?P<reason>Invalid (?:password|user))")
_DECISION = re.compile(r"(?P<zid>[0-9a-f]+) on (?P<subject>\S+) is (?P<verdict>authorized|unauthorized) to "
                       r"(?P<message>[\w/ ]+?) \((?P<flow>ingress|egress)\) on (?P<key>\S+)")
_CACHED_DENIAL = re.compile(r"Using cached result: (?P<zid>[0-9a-f]+) is unauthorized to (?P<message>[\w/ ]+?) "
                            r"\((?P<flow>ingress|egress)\) on (?P<key>\S+)")
_CACHING = re.compile(r"ACL \((?P<flow>ingress|egress)\): caching permissions for `(?P<key>[^`]*)`")
# Zenoh's words for a message, as the ACL configuration names it (docker/router/cell-router.json5)
_MESSAGES = {"Query": "query", "Reply": "reply", "Put": "put", "Delete": "delete",
             "Declare/Undeclare Subscriber": "declare_subscriber", "Declare/Undeclare Queryable": "declare_queryable",
             "Declare/Undeclare Liveliness Token": "liveliness_token", "Liveliness Query": "liveliness_query",
             "Declare Liveliness Subscriber": "declare_liveliness_subscriber"}
_USERNAME = re.compile(r"Username\((?P<user>[^)]*)\)")
_INTERFACE = re.compile(r"Interface\((?P<interface>[^)]*)\)")


@dataclass(frozen=True)
class RouterEvent:
    kind: str             # accepted | login_refused | access_denied | zenoh_warning; before AclDecisions also
    #                       acl_caching (a key's permissions being cached) and acl_allowed
    thread: str           # the Rust thread that logged it (accept threads pair a refusal with its peer)
    fields: dict = field(default_factory=dict)


def parse_line(line: str) -> RouterEvent | None:
    """One line of Zenoh's tracing output as an event, or None for what the router need not report."""
    head = _HEAD.match(_ANSI.sub("", line).strip())
    if head is None:
        return None
    level, rest = head["level"], head["rest"]
    thread = f"{head['thread'] or ''}#{head['tid']}"
    if m := _ACCEPTED.search(rest):
        return RouterEvent("accepted", thread, {"local": m["local"], "peer": m["peer"]})
    if m := _REFUSED.search(rest):
        reason = "unknown user" if m["reason"] == "Invalid user" else "wrong password"
        return RouterEvent("login_refused", thread, {"reason": reason})
    if m := _DECISION.search(rest):
        user = _USERNAME.search(m["subject"])
        interface = _INTERFACE.search(m["subject"])
        return RouterEvent("access_denied" if m["verdict"] == "unauthorized" else "acl_allowed", thread, {
            "user": user["user"] if user else None, "interface": interface["interface"] if interface else None,
            "zid": m["zid"], "message": _message_name(m["message"]), "flow": m["flow"], "key": m["key"]})
    if m := _CACHED_DENIAL.search(rest):
        return RouterEvent("access_denied", thread, {
            "user": None, "interface": None, "zid": m["zid"], "message": _message_name(m["message"]),
            "flow": m["flow"], "key": m["key"], "cached": True})
    if m := _CACHING.search(rest):
        return RouterEvent("acl_caching", thread, {"flow": m["flow"], "key": m["key"]})
    if level in ("WARN", "ERROR"):
        target, _, text = rest.partition(": ")
        return RouterEvent("zenoh_warning", thread, {"level": level.lower(), "target": target, "text": text[:500]})
    return None


def _message_name(words: str) -> str:
    return _MESSAGES.get(words, words.lower().replace("/", "_").replace(" ", "_"))


class AclDecisions:
    """Tells the denials of messages from the decisions Zenoh logs while it caches a key's permissions.

    A caching block is the decisions on one thread for the key and flow of its "caching permissions"
    line and for one session (the zid of its first decision), until that thread says anything else.
    A denial read from the cache names only the session's zid: its user is the one the zid's last
    decision named (of the last `remember` sessions)."""

    def __init__(self, remember: int = 4096) -> None:
        self._caching: dict[str, list] = {}  # thread -> [flow, key, zid or None] being cached
        self._users: dict[str, tuple[str | None, str | None]] = {}  # zid -> (user, interface)
        self._remember = remember

    def see(self, event: RouterEvent) -> RouterEvent | None:
        """None for what is not a denial of a message, else the event (a cached denial with its user)."""
        f = event.fields
        if event.kind == "acl_caching":
            self._caching[event.thread] = [f["flow"], f["key"], None]
            return None
        if event.kind not in ("access_denied", "acl_allowed"):
            self._caching.pop(event.thread, None)
            return event
        if f.get("user") is not None:
            self._users.pop(f["zid"], None)  # most recent last: the oldest are forgotten first
            self._users[f["zid"]] = (f["user"], f["interface"])
            if len(self._users) > self._remember:
                del self._users[next(iter(self._users))]
        if f.get("cached"):
            self._caching.pop(event.thread, None)
            user, interface = self._users.get(f["zid"], (None, None))
            fields = {k: v for k, v in f.items() if k != "cached"}
            return RouterEvent(event.kind, event.thread, {**fields, "user": user, "interface": interface})
        block = self._caching.get(event.thread)
        if block and block[:2] == [f["flow"], f["key"]] and block[2] in (None, f["zid"]):
            block[2] = f["zid"]
            return None  # the permissions of a key being cached, not a message
        self._caching.pop(event.thread, None)
        return event if event.kind == "access_denied" else None


class Peers:
    """The TCP peer each accept thread took last: a refused login is reported with it."""

    def __init__(self) -> None:
        self._last: dict[str, str] = {}

    def see(self, event: RouterEvent) -> RouterEvent | None:
        """None for an `accepted` (remembered), else the event, a refusal completed with its peer."""
        if event.kind == "accepted":
            self._last[event.thread] = event.fields["peer"]
            return None
        if event.kind == "login_refused":
            peer = self._last.get(event.thread)
            return RouterEvent(event.kind, event.thread, {**event.fields, "peer": peer})
        return event


def throttle_key(event: RouterEvent) -> tuple:
    """Events alike for the rate limit: the same refusal from one host, the same denial for one user."""
    f = event.fields
    if event.kind == "login_refused":
        host = (f.get("peer") or "").rsplit(":", 1)[0]
        return (event.kind, host, f["reason"])
    if event.kind == "access_denied":
        return (event.kind, f["user"], f["message"], f["flow"], f["key"])
    return (event.kind, f.get("target"), f.get("text"))


class Throttle:
    """At most `burst` reports of alike events per `period_s`; the rest are counted, then summed up.

    `offer(key, now)` says whether to report this one and how many alike were held back since
    the last report; `pending(now)` lists (key, held back) whose period has ended with nothing reported.
    """

    def __init__(self, burst: int = 5, period_s: float = 60.0) -> None:
        self.burst, self.period_s = burst, period_s
        self._windows: dict[tuple, list] = {}  # key -> [window start, reported in window, held back]

    def offer(self, key: tuple, now: float) -> tuple[bool, int]:
        window = self._windows.get(key)
        if window is None or now - window[0] >= self.period_s:
            held = window[2] if window else 0
            self._windows[key] = [now, 1, 0]
            return True, held
        if window[1] < self.burst:
            window[1] += 1
            held, window[2] = window[2], 0
            return True, held
        window[2] += 1
        return False, 0

    def pending(self, now: float) -> list[tuple[tuple, int]]:
        """Held-back counts of periods that have ended (each given once), oldest keys first."""
        due = []
        for key, window in list(self._windows.items()):
            if now - window[0] >= self.period_s:
                if window[2]:
                    due.append((key, window[2]))
                del self._windows[key]
        return due
