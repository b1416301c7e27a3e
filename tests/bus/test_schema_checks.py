"""Schema.check refuses exactly what it did before its fast paths: every field kind, both entry points."""
import math

import numpy as np
import pytest

from pbdcell.bus.schema import Field, MessageError, Schema

EVERY_KIND = Schema("test.kinds", 1, "one field of each kind", (
    Field("i", "int", ""), Field("f", "float", ""), Field("fin", "finite", ""), Field("s", "str", ""),
    Field("b", "bool", ""), Field("vec", "vec3", ""), Field("q", "quat", ""), Field("m", "mat3", ""),
    Field("vl", "vec3_list", ""), Field("l", "list", ""), Field("d", "dict", ""), Field("a", "any", ""),
    Field("maybe", "float", "", nullable=True), Field("optional", "str", "", required=False),
))

GOOD = dict(i=1, f=0.5, fin=2, s="x", b=False, vec=[1.0, 2, 3.0], q=(0.0, 0.0, 0.0, 1.0),
            m=[[1.0, 0, 0], [0, 1.0, 0], (0, 0, 1.0)], vl=[[1.0, 2.0, 3.0], (4, 5, 6)], l=(), d={}, a=object(), maybe=None)


class FloatList(list):
    pass


def test_a_good_message_passes_both_ways_with_numpy_and_subclassed_values():
    assert EVERY_KIND.build(**GOOD)["i"] == 1
    assert EVERY_KIND.check({"schema": "test.kinds", "v": 1, **GOOD, "optional": "y"})
    numpy_values = dict(GOOD, f=np.float64(0.5), vec=FloatList([np.float64(1.0), 2.0, 3.0]))
    EVERY_KIND.build(**numpy_values)


@pytest.mark.parametrize("name, bad", [
    ("i", True), ("i", 1.0), ("i", None), ("f", True), ("f", "1"), ("fin", math.inf), ("fin", math.nan),
    ("s", b"x"), ("b", 0), ("vec", [1.0, 2.0]), ("vec", [1.0, 2.0, True]), ("vec", [1.0, 2.0, "3"]), ("vec", {1, 2, 3}),
    ("vec", np.zeros(3)), ("q", [0.0, 0.0, 1.0]), ("m", [[1.0, 0, 0], [0, 1.0, 0]]), ("m", [[1.0, 0, 0]] * 2 + [[0, 0]]),
    ("vl", [[1.0, 2.0, 3.0], [1.0, False, 2.0]]), ("vl", "abc"), ("l", {}), ("d", []), ("a", None), ("optional", 3),
])
def test_each_kind_refuses_what_it_should(name, bad):
    with pytest.raises(MessageError, match=f"field '{name}' is not a valid"):
        EVERY_KIND.build(**dict(GOOD, **{name: bad}))
    with pytest.raises(MessageError, match=f"field '{name}' is not a valid"):
        EVERY_KIND.check({"schema": "test.kinds", "v": 1, **GOOD, name: bad})


def test_missing_required_fields_are_refused_and_optional_ones_are_not():
    values = dict(GOOD)
    del values["maybe"]
    with pytest.raises(MessageError, match="missing field 'maybe'"):
        EVERY_KIND.build(**values)
    assert "optional" not in EVERY_KIND.build(**GOOD)


def test_build_still_checks_a_schema_or_version_passed_in():
    with pytest.raises(MessageError, match="expected schema"):
        EVERY_KIND.build(**GOOD, schema="other")
    with pytest.raises(MessageError, match="version 2 not supported"):
        EVERY_KIND.build(**GOOD, v=2)
    assert EVERY_KIND.build(**GOOD, schema="test.kinds", v=1)["v"] == 1


def test_a_built_message_is_encoded_without_a_second_check_and_anything_else_is_checked():
    import msgpack

    from pbdcell.bus.contract import TIP_POSE
    from pbdcell.bus.schema import MessageError

    tip = TIP_POSE.build(seq=1, frame=2, mocap_timestamp_s=0.1, receive_time_ns=3, tip_mm=[1.0, 2.0, 3.0],
                         orientation_xyzw=[0.0, 0.0, 0.0, 1.0], residual_mm=0.1, quality=0.9, method="markers")
    assert TIP_POSE.encode(tip, checked=True) == TIP_POSE.encode(tip)
    assert TIP_POSE.decode(TIP_POSE.encode(tip, checked=True)) == tip
    broken = {**tip, "tip_mm": [1.0, 2.0]}
    with pytest.raises(MessageError, match="tip_mm"):
        TIP_POSE.encode(broken)
    # `checked` is the caller's word that the message is fresh from build: it is not checked again ...
    assert msgpack.unpackb(TIP_POSE.encode(broken, checked=True))["tip_mm"] == [1.0, 2.0]
    # ... and a subscriber still refuses it
    with pytest.raises(MessageError, match="tip_mm"):
        TIP_POSE.decode(TIP_POSE.encode(broken, checked=True))
