"""The tracker service's drift check on the simulator's frames: a step of the bar's whole view is
taken out of the tips, and the pointer's own markers never count as the fixture."""
import numpy as np

from pbdcell.bus.packed import pack_vec3
from pbdcell.simulation import scenarios
from pbdcell_tracker.main import Tracker, TrackerSettings

STEP_MM = np.array([0.05, -0.1, 0.6])  # the bar warmed: everything it sees moved, mostly along depth


def tip_errors(drift_check: bool, scenario, step_at: int) -> tuple[np.ndarray, np.ndarray, Tracker]:
    """(frame index, published tip - true tip) of every tip, the bar stepping at `step_at`."""
    tracker = Tracker(TrackerSettings(drift_check=drift_check))
    index, errors = [], []
    for k in range(scenario.frame_count):
        sim = scenario.frame_at(k)
        if sim.dropped:
            continue
        markers = sim.markers_mm + (STEP_MM if k >= step_at else 0.0)
        message = tracker.on_frame({"frame": k, "mocap_timestamp_s": sim.time_s, "receive_time_ns": k,
                                    "markers_mm": pack_vec3(markers), "rigid_bodies": []}, lambda m: None)
        if message is not None:
            index.append(k)
            errors.append(np.array(message["tip_mm"]) - scenario.tip_mocap_mm[k])
    return np.array(index), np.array(errors), tracker


def test_a_step_of_the_bar_is_taken_out_of_the_tips():
    scenario = scenarios.make_scenario("calibration", 3)
    step_at = scenario.frame_count // 2
    for drift_check, expected in ((False, STEP_MM), (True, np.zeros(3))):
        index, errors, tracker = tip_errors(drift_check, scenario, step_at)
        before = errors[(index >= 240) & (index < step_at)].mean(axis=0)
        after = errors[index >= step_at + 120].mean(axis=0)  # the correction settles within a second
        assert np.allclose(after - before, expected, atol=0.02), (drift_check, after - before)
    status = tracker.drift_status()
    assert status["state"] == "referenced" and status["steps"] == 1
    assert status["reference_markers"] == len(scenario.world.other_markers_mm)


def test_tips_say_which_reference_they_are_corrected_to():
    scenario = scenarios.make_scenario("dwell", 4)
    tracker = Tracker(TrackerSettings())
    taken = []
    tracker._on_reference = taken.append
    messages = []
    for k in range(300):
        sim = scenario.frame_at(k)
        if not sim.dropped:
            messages.append(tracker.on_frame({"frame": k, "mocap_timestamp_s": sim.time_s, "receive_time_ns": 10 + k,
                                               "markers_mm": pack_vec3(sim.markers_mm), "rigid_bodies": []},
                                              lambda m: None))
    tips = [m for m in messages if m is not None]
    first_corrected = next(i for i, m in enumerate(tips) if "fixture_reference" in m)
    assert 100 < first_corrected < 140  # after one second of frames (120), the reference is taken
    assert len(taken) == 1 and all(m["fixture_reference"] == taken[0].reference_id for m in tips[first_corrected:])
    assert all("fixture_shift_mm" not in m for m in tips[:first_corrected])
    assert max(np.linalg.norm(m["fixture_shift_mm"]) for m in tips[first_corrected:]) < 0.1
    pointer = np.array(scenario.markers_true_mm[0])
    reference = np.array(taken[0].markers_mocap_mm)
    assert np.linalg.norm(reference[:, None, :] - pointer[None], axis=2).min() > 50  # no pointer marker in it


def test_a_fixture_out_of_sight_is_reported_and_the_last_correction_holds():
    scenario = scenarios.make_scenario("dwell", 5)
    tracker = Tracker(TrackerSettings())
    fixture = scenario.world.other_markers_mm
    states, shifts = [], []
    for k in range(400):
        sim = scenario.frame_at(k)
        if sim.dropped:
            continue
        markers = sim.markers_mm + (STEP_MM if k >= 200 else 0.0)
        if k >= 300:  # someone stands between the bar and the fixture
            near = np.linalg.norm(markers[:, None] - fixture[None], axis=2).min(axis=1) < 5
            markers = markers[~near]
        message = tracker.on_frame({"frame": k, "mocap_timestamp_s": sim.time_s, "receive_time_ns": k,
                                    "markers_mm": pack_vec3(markers), "rigid_bodies": []}, lambda m: None)
        states.append((k, tracker.drift_status()["state"]))
        if message is not None and k >= 300:
            shifts.append(message["fixture_shift_mm"])
    assert {s for k, s in states if 150 <= k < 355} == {"referenced"}
    assert {s for k, s in states if k >= 365} == {"fixture_not_seen"}
    assert np.allclose(shifts, shifts[0]) and np.allclose(shifts[0], STEP_MM, atol=0.03)


def test_with_motives_rigid_body_the_pointers_labelled_markers_never_join_the_fixture():
    """Method rigid_body: the pointer's rows are the markers Motive labels with its rigid body; a
    pointer lying still while the reference is taken stays out of it. Through the codec, as
    capture publishes frames."""
    from pbdcell import natnet
    from pbdcell.mocap import mocap_frame_message
    from pbdcell.natnet.versions import NEWEST_KNOWN
    from pbdcell.simulation import playback

    tracker = Tracker(TrackerSettings(method="rigid_body"))
    tips = []
    for number, (frame, _step) in enumerate(playback.frames("dwell", rate_hz=120.0, seed=2)):
        if number == 300:
            break
        if frame is None:
            continue
        decoded = natnet.decode(natnet.encode(frame, NEWEST_KNOWN), NEWEST_KNOWN, arrays=True)
        message = mocap_frame_message(decoded, seq=number, source="sim", receive_time_ns=number)
        tracker.on_frame(message, tips.append)
    reference = np.array(tracker.drift.reference.markers_mocap_mm)
    world = scenarios.make_scenario("dwell", 2).world
    assert len(reference) == len(world.other_markers_mm)
    assert np.linalg.norm(reference[:, None] - world.other_markers_mm[None], axis=2).min(axis=1).max() < 1.0
    assert tips[-1]["fixture_reference"] == tracker.drift.reference.reference_id
