"""Command-channel messages, the handshake payload variants in use, and malformed packets."""
import struct

import pytest

from pbdcell import natnet
from pbdcell.errors import PbdError
from pbdcell.natnet import NatNetError


def header(message_id, payload):
    return struct.pack("<HH", message_id, len(payload)) + payload


def roundtrip(message, version=(3, 0)):
    packet = natnet.encode(message, version)
    decoded = natnet.decode(packet, version)
    assert natnet.encode(decoded, version) == packet
    return packet, decoded


def test_error_type_is_a_pbd_error():
    assert issubclass(NatNetError, PbdError)


def test_message_ids_and_peek():
    assert (natnet.NAT_CONNECT, natnet.NAT_FRAMEOFDATA, natnet.NAT_DISCOVERY, natnet.NAT_UNRECOGNIZED_REQUEST) == (0, 7, 14, 100)
    assert natnet.peek_message_id(natnet.encode({"message": "KEEPALIVE"})) == natnet.NAT_KEEPALIVE
    assert natnet.MESSAGE_NAMES[natnet.NAT_ECHORESPONSE] == "ECHORESPONSE"
    with pytest.raises(NatNetError):
        natnet.peek_message_id(b"\x07")


def test_request_and_response_kinds():
    packet, request = roundtrip({"message": "REQUEST", "command": "FrameRate"})
    assert packet == b"\x02\x00\x0a\x00FrameRate\x00" and request == {"message": "REQUEST", "command": "FrameRate"}
    assert roundtrip({"message": "RESPONSE", "value": 120.0})[0] == b"\x03\x00\x04\x00\x00\x00\xf0\x42"
    assert roundtrip({"message": "RESPONSE", "value": 120.0})[1]["value"] == 120.0
    assert roundtrip({"message": "RESPONSE", "value": 2})[1] == {"message": "RESPONSE", "value": 2, "value_type": "int"}
    assert roundtrip({"message": "RESPONSE", "value": -1})[1]["value"] == -1
    _, text = roundtrip({"message": "RESPONSE", "value": "Bitstream,4.2"})
    assert text == {"message": "RESPONSE", "value": "Bitstream,4.2", "value_type": "string"}
    assert roundtrip({"message": "RESPONSE", "value": 0.0, "value_type": "float"})[0][4:] == b"\0" * 4
    with pytest.raises(NatNetError):
        natnet.encode({"message": "RESPONSE", "value": [1]})


def test_text_echo_and_empty_messages():
    _, text = roundtrip({"message": "MESSAGESTRING", "text": "hello"})
    assert text == {"message": "MESSAGESTRING", "text": "hello"}
    _, echo = roundtrip({"message": "ECHORESPONSE", "client_timestamp": 5, "server_ticks": 2**63})
    assert echo["server_ticks"] == 2**63
    for name in ("KEEPALIVE", "REQUEST_MODELDEF", "REQUEST_FRAMEOFDATA", "DISCONNECT"):
        packet, decoded = roundtrip({"message": name})
        assert len(packet) == 4 and decoded == {"message": name}
    _, stale = roundtrip({"message": "UNRECOGNIZED_REQUEST", "payload": "deadbeef"})
    assert stale["payload"] == "deadbeef"


def test_python_sample_keepalive_with_uncounted_nul():
    packet = b"\x0a\x00\x00\x00\x00"  # NatNetClient.py: packet_size 0, then a NUL anyway
    decoded = natnet.decode(packet)
    assert decoded == {"message": "KEEPALIVE", "trailing_nul": True}
    assert natnet.encode(decoded) == packet


def test_serverinfo_partial_for_each_generation():
    info = {"message": "SERVERINFO", "app_name": "pbdcell-sim", "app_version": [1, 0, 0, 0],
            "clock_frequency_hz": 10_000_000, "multicast": False}
    packet, decoded = roundtrip(info, (3, 0))
    assert len(packet) == 283
    assert decoded["natnet_version"] == [3, 0, 0, 0]  # defaults to the version encoded for
    assert (decoded["data_port"], decoded["multicast"], decoded["multicast_address"]) == (1511, False, "239.255.42.99")
    old = {"message": "SERVERINFO", "app_name": "Motive", "natnet_version": [2, 9, 0, 0]}
    packet, decoded = roundtrip(old, (2, 9))
    assert len(packet) == 268 and decoded["clock_frequency_hz"] is None
    with pytest.raises(NatNetError, match="256"):
        natnet.encode({"message": "SERVERINFO", "app_name": "x" * 300})


def test_connect_variants_in_use():
    # SDK 4.x Python sample: "Ping", zeros to 264, options (0, 4.2.0.0), two NULs: 271 bytes
    python_payload = b"Ping".ljust(264, b"\0") + bytes([0, 4, 2, 0, 0]) + b"\0\0"
    c = natnet.decode(header(0, python_payload))
    assert (c["app_name"], c["bitstream_version"], c["subscribed_data_only"], c["trailing"]) == (
        "Ping", [4, 2, 0, 0], False, "0000")
    assert natnet.encode(c) == header(0, python_payload)
    # SDK 4.x C++: zeroed sSender, sConnectionOptions, 4 more bytes: 273 bytes
    cpp_payload = bytes(264) + bytes([1, 4, 1, 0, 0]) + bytes(4)
    c = natnet.decode(header(0, cpp_payload))
    assert c["subscribed_data_only"] is True and c["bitstream_version"] == [4, 1, 0, 0]
    assert natnet.encode(c) == header(0, cpp_payload)
    # TimSchneider natnet: just "Ping\0"; old PacketClient: empty
    for payload in (b"Ping\0", b""):
        c = natnet.decode(header(0, payload))
        assert c == {"message": "CONNECT", "payload": payload.hex()}
        assert natnet.encode(c) == header(0, payload)
    # a client asking for a bitstream version, written from a partial dict
    packet, c = roundtrip({"message": "CONNECT", "app_name": "pbdcell", "bitstream_version": [4, 2, 0, 0]})
    assert len(packet) == 4 + 269 and c["subscribed_data_only"] is False


@pytest.mark.parametrize("packet, match", [
    (b"", "4-byte header"),
    (b"\x07\x00", "4-byte header"),
    (b"\x63\x00\x00\x00", "unknown NatNet message id 99"),
    (b"\x02\x00\x05\x00abc", "declares 5 payload bytes but the packet carries 3"),
    (b"\x02\x00\x03\x00abc", "not NUL-terminated"),
    (b"\x0c\x00\x04\x00abcd", "expected 8"),
    (b"\x01\x00\x04\x00abcd", "SERVERINFO payload is 4 bytes"),
    (b"\x07\x00\x04\x00\x01\x00\x00\x00", "truncated"),
])
def test_malformed_packets(packet, match):
    with pytest.raises(NatNetError, match=match):
        natnet.decode(packet, (3, 0))


def test_absurd_counts_are_refused_before_allocating():
    frame = bytearray(natnet.encode({"message": "FRAMEOFDATA"}, (3, 0)))
    frame[12:16] = struct.pack("<i", 2**31 - 1)  # unlabeled-marker count
    with pytest.raises(NatNetError, match="count 2147483647 does not fit"):
        natnet.decode(bytes(frame), (3, 0))
    frame[12:16] = struct.pack("<i", -5)
    with pytest.raises(NatNetError, match="count -5"):
        natnet.decode(bytes(frame), (3, 0))


def test_trailing_bytes_and_bad_end_tag():
    frame = natnet.encode({"message": "FRAMEOFDATA"}, (3, 0))
    longer = header(7, frame[4:] + b"\0")
    with pytest.raises(NatNetError, match="left over"):
        natnet.decode(longer, (3, 0))
    bad_tag = header(7, frame[4:-4] + b"\1\0\0\0")
    with pytest.raises(NatNetError, match="end-of-data"):
        natnet.decode(bad_tag, (3, 0))


@pytest.mark.parametrize("version", [(2, 4), (5, 0), (1, 9), "x.y", None, (3,), "3"])
def test_unsupported_versions(version):
    with pytest.raises(NatNetError, match="version"):
        natnet.decode(natnet.encode({"message": "KEEPALIVE"}), version)


def test_versions_accept_strings_and_four_parts():
    packet = natnet.encode({"message": "FRAMEOFDATA", "frame": 3}, "4.1")
    assert natnet.decode(packet, (4, 1, 0, 0))["frame"] == 3


@pytest.mark.parametrize("message, match", [
    ({"message": "NOPE"}, "unknown message"),
    ({"message": "FRAMEOFDATA", "rigid_bodies": [{"position": [1, 2]}]}, r"rigid_bodies\[0\]: position must have 3"),
    ({"message": "FRAMEOFDATA", "labeled_markers": [{"size": "big"}]}, r"labeled_markers\[0\]"),
    ({"message": "FRAMEOFDATA", "rigid_bodies": "no"}, "must be a list"),
    ({"message": "FRAMEOFDATA", "frame": "x"}, "suffix|frame"),
    ({"message": "MODELDEF", "descriptions": [{"type": "gizmo"}]}, "unknown description type"),
    ({"message": "SERVERINFO", "app_version": [1, 2, 3]}, "4 integers"),
    ({"message": "ECHOREQUEST", "client_timestamp": -1}, "timestamps"),
    ({"message": "REQUEST", "command": "a\0b"}, "NUL"),
])
def test_bad_message_dicts(message, match):
    with pytest.raises(NatNetError, match=match):
        natnet.encode(message, (3, 0))


def test_device_descriptions_need_30():
    with pytest.raises(NatNetError, match="do not exist in NatNet 2.9"):
        natnet.encode({"message": "MODELDEF", "descriptions": [{"type": "camera"}]}, (2, 9))
