import copy
import json

import numpy as np
import pytest

from pbdcell.errors import PbdError
from pbdcell.tracking import TrackingError, default_pointer_model, load_pointer_model, pointer_model_dict
from pbdcell.tracking.model import tip_distance_from_markers_mm


def default_dict():
    return pointer_model_dict(default_pointer_model())


def test_default_model_is_a_plausible_welding_pointer():
    model = default_pointer_model()
    sides = sorted(model.distances_mm[np.triu_indices(3, 1)])
    assert 40 <= sides[0] and sides[-1] <= 90
    assert min(np.diff(sides)) >= 10
    assert 150 <= tip_distance_from_markers_mm(model) <= 200
    assert model.tip_radius_mm == 3.0


def test_round_trip_through_json():
    model = default_pointer_model()
    again = load_pointer_model(json.loads(json.dumps(pointer_model_dict(model))))
    np.testing.assert_allclose(again.markers_mm, model.markers_mm)
    np.testing.assert_allclose(again.tip_mm, model.tip_mm)
    assert again.name == model.name


def test_nearly_equal_sides_are_refused_with_the_pair_named():
    data = default_dict()
    data["markers_mm"] = [[0, 0, 0], [60, 0, 0], [30, 55, 0]]  # isosceles-ish: 60, 62.6, 62.6
    with pytest.raises(TrackingError, match="cannot be told apart"):
        load_pointer_model(data)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.pop("tip_mm"), "missing field 'tip_mm'"),
        (lambda d: d.update(markers_mm=[[0, 0, 0], [1, 2, 3]]), "at least 3 markers"),
        (lambda d: d.update(tip_mm=[0, "a", 0]), "tip_mm"),
        (lambda d: d.update(tip_mm=[0, float("nan"), 0]), "finite"),
        (lambda d: d.update(tip_radius_mm=-1), "tip_radius_mm"),
        (lambda d: d.update(markers_mm=[[0, 0, 0], [20, 0, 0], [70, 0, 0]]), "collinear"),
    ],
)
def test_bad_models_raise_a_tracking_error(mutate, message):
    data = copy.deepcopy(default_dict())
    mutate(data)
    with pytest.raises(TrackingError, match=message):
        load_pointer_model(data)


def test_tracking_error_is_a_pbd_error():
    assert issubclass(TrackingError, PbdError)
    with pytest.raises(PbdError):
        load_pointer_model([1, 2, 3])
