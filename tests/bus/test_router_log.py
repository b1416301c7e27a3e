"""Reading Zenoh's log lines (as zenohd 1.10 writes them, colours included) and the rate limit."""
from pbdcell.bus.router_log import AclDecisions, Peers, Throttle, parse_line, throttle_key

ACCEPTED = ("\x1b[2m2026-12-17T02:55:18.118396Z\x1b[0m \x1b[34mDEBUG\x1b[0m acc-0 ThreadId(05) "
            "\x1b[2mzenoh_link_tcp::unicast\x1b[0m\x1b[2m:\x1b[0m Accepted TCP connection on 127.0.0.1:17447: "
            "127.0.0.1:57580")
REFUSED = ("2026-12-17T02:55:18.119092Z DEBUG acc-0 ThreadId(05) zenoh_transport::unicast::establishment::accept: "
           "UsrPwd extension - Recv OpenSyn. Invalid password. at /root/.cargo/git/checkouts/zenoh/usrpwd.rs:424.")
UNKNOWN = REFUSED.replace("Invalid password", "Invalid user")
DENIED = ("2026-12-17T02:55:20.263735Z TRACE  rx-0 ThreadId(08) zenoh::net::routing::interceptor::access_control: "
          "4a9d3db0151b0137988fcf1c992fcd51 on Interface(lo)+Username(capture)+Transport(Tcp)+"
          "4a9d3db0151b0137988fcf1c992fcd51 is unauthorized to Put (ingress) on pbd/acl/planner/foo")
WARNING = "2026-12-17T02:55:20.263735Z  WARN net-0 ThreadId(03) zenoh::net::runtime: something odd"
NOISE = "2026-12-17T02:55:20.264347Z DEBUG  rx-0 ThreadId(08) zenoh_transport::unicast::universal::link: RX task failed"


def test_refusals_and_denials_are_recognised():
    peers = Peers()
    assert peers.see(parse_line(ACCEPTED)) is None
    refused = peers.see(parse_line(REFUSED))
    assert refused.kind == "login_refused" and refused.fields == {"reason": "wrong password", "peer": "127.0.0.1:57580"}
    assert parse_line(UNKNOWN).fields["reason"] == "unknown user"
    denied = parse_line(DENIED)
    assert denied.kind == "access_denied"
    assert denied.fields == {"user": "capture", "interface": "lo", "zid": "4a9d3db0151b0137988fcf1c992fcd51",
                             "message": "put", "flow": "ingress", "key": "pbd/acl/planner/foo"}
    assert parse_line(WARNING).fields == {"level": "warn", "target": "zenoh::net::runtime", "text": "something odd"}
    assert parse_line(NOISE) is None and parse_line("not a log line") is None and parse_line("") is None


UI_ZID, TRACKER_ZID = "db3e877928c57ca607d2c3d21fed739b", "7e67aef7b1420b62667fe9f7572577b0"


def _acl_line(text: str, thread: str = "rx-1 ThreadId(09)") -> str:
    return f"2026-12-17T21:02:11.503911Z TRACE  {thread} zenoh::net::routing::interceptor::access_control: {text}"


def _decision(zid: str, user: str, verdict: str, message: str, key: str, flow: str = "ingress") -> str:
    return _acl_line(f"{zid} on Interface(lo)+Username({user})+Transport(Tcp)+{zid} is {verdict} to {message} "
                     f"({flow}) on {key}")


def _caching(key: str, flow: str = "ingress") -> str:
    return _acl_line(f"ACL ({flow}): caching permissions for `{key}` ...")


def _events(lines: list[str]) -> list:
    decisions = AclDecisions()
    return [e for e in (decisions.see(parse_line(line)) for line in lines) if e is not None]


def test_the_permissions_zenoh_caches_for_a_key_are_not_denials():
    # what the router logs when the UI's health probe first asks for the tracker's token (zenoh 1.10)
    key = "pbd/acl/health/tracker"
    probe = [_caching(key)] + [_decision(UI_ZID, "ui", verdict, message, key) for verdict, message in (
        ("unauthorized", "Query"), ("unauthorized", "Reply"), ("unauthorized", "Put"), ("unauthorized", "Delete"),
        ("authorized", "Declare/Undeclare Subscriber"), ("unauthorized", "Declare/Undeclare Queryable"),
        ("unauthorized", "Declare/Undeclare Liveliness Token"), ("authorized", "Liveliness Query"))]
    probe += [_caching(key, "egress"), _decision(UI_ZID, "ui", "unauthorized", "Liveliness Query", key, "egress")]
    assert _events(probe) == []
    # a message denied after that block, on the same thread, is reported
    put = _decision(TRACKER_ZID, "tracker", "unauthorized", "Put", "pbd/acl/planner/x")
    (denied,) = _events(probe + [put])
    assert (denied.fields["user"], denied.fields["message"], denied.fields["key"]) == ("tracker", "put",
                                                                                     "pbd/acl/planner/x")
    # so is another session's message on the key being cached, and one on another thread
    other = _decision(TRACKER_ZID, "tracker", "unauthorized", "Query", key)
    assert len(_events(probe[:3] + [other])) == 1
    assert len(_events(probe[:3] + [other.replace("rx-1 ThreadId(09)", "rx-0 ThreadId(08)")])) == 1


def test_a_denial_from_the_cache_names_the_user_of_its_session():
    key = "pbd/acl/health/tracker"
    cached = _acl_line(f"Using cached result: {UI_ZID} is unauthorized to Query (ingress) on {key}")
    (denied,) = _events([_caching(key), _decision(UI_ZID, "ui", "unauthorized", "Query", key), cached])
    assert denied.kind == "access_denied"
    assert denied.fields == {"user": "ui", "interface": "lo", "zid": UI_ZID, "message": "query", "flow": "ingress",
                             "key": key}
    (unknown,) = _events([cached])  # a session not seen before: denied all the same, its user unknown
    assert unknown.fields["user"] is None and unknown.fields["message"] == "query"


def test_a_denied_declaration_is_named_as_the_acl_configuration_names_it():
    line = _decision(TRACKER_ZID, "tracker", "unauthorized", "Declare/Undeclare Subscriber", "pbd/acl/**")
    (denied,) = _events([line])
    assert (denied.fields["message"], denied.fields["key"]) == ("declare_subscriber", "pbd/acl/**")
    liveliness = _decision(TRACKER_ZID, "tracker", "unauthorized", "Declare Liveliness Subscriber", "pbd/**")
    assert _events([liveliness])[0].fields["message"] == "declare_liveliness_subscriber"
    assert _events([_decision(TRACKER_ZID, "tracker", "authorized", "Put", "pbd/acl/tracker/tip")]) == []


def test_a_refusal_on_another_accept_thread_gets_no_peer_of_this_one():
    peers = Peers()
    peers.see(parse_line(ACCEPTED))
    other = REFUSED.replace("acc-0 ThreadId(05)", "acc-1 ThreadId(06)")
    assert peers.see(parse_line(other)).fields["peer"] is None


def test_the_throttle_reports_a_few_alike_then_counts_the_rest():
    throttle = Throttle(burst=3, period_s=60.0)
    key = throttle_key(parse_line(DENIED))
    offers = [throttle.offer(key, now=100.0 + i) for i in range(10)]
    assert offers[:3] == [(True, 0)] * 3 and offers[3:] == [(False, 0)] * 7
    other = throttle_key(parse_line(DENIED.replace("planner/foo", "planner/bar")))
    assert throttle.offer(other, now=110.0) == (True, 0)  # a different key is not held back
    assert throttle.pending(now=150.0) == []  # the period has not ended
    assert throttle.pending(now=161.0) == [(key, 7)]
    assert throttle.pending(now=161.0) == []  # given once
    assert throttle.offer(key, now=162.0) == (True, 0)


def test_a_new_period_reports_what_the_last_one_held_back():
    throttle = Throttle(burst=1, period_s=10.0)
    key = ("access_denied", "capture", "put", "ingress", "k")
    assert throttle.offer(key, 0.0) == (True, 0)
    assert throttle.offer(key, 1.0) == (False, 0)
    assert throttle.offer(key, 2.0) == (False, 0)
    assert throttle.offer(key, 10.5) == (True, 2)


def test_refusals_from_one_host_are_alike_whatever_the_port():
    a = Peers()
    a.see(parse_line(ACCEPTED))
    first = a.see(parse_line(REFUSED))
    a.see(parse_line(ACCEPTED.replace("127.0.0.1:57580", "127.0.0.1:60000")))
    second = a.see(parse_line(REFUSED))
    assert throttle_key(first) == throttle_key(second) == ("login_refused", "127.0.0.1", "wrong password")
