"""The drift check: a reference from the static markers, each frame's offset, steps of the bar."""
import numpy as np
import pytest

from pbdcell.tracking.fixture import DriftCheck, FixtureReference, fixture_offset_mm, static_markers

FIXTURE_MM = np.array([[-420.0, 5.0, -260.0], [-320.0, 5.0, -260.0], [-420.0, 5.0, -400.0], [-300.0, 30.0, -390.0]])


def frames_of(rng, count, offset=(0.0, 0.0, 0.0), sigma_mm=0.05, moving=True):
    """Frames of the fixture (moved by `offset`) and two markers of something moving."""
    frames = []
    for k in range(count):
        rows = FIXTURE_MM + offset + rng.normal(0, sigma_mm, FIXTURE_MM.shape)
        if moving:
            rows = np.vstack([rows, [[10.0 + 2 * k, 100.0, 0.0], [50.0, 100.0 - 3 * k, 20.0]]])
        frames.append(rng.permutation(rows).tolist())
    return frames


def test_the_reference_holds_the_markers_that_stayed_put_and_none_that_moved():
    rng = np.random.default_rng(1)
    frames = frames_of(rng, 120)
    found = np.array(sorted(static_markers(frames)))
    assert found.shape == (4, 3)
    assert np.allclose(found, sorted(FIXTURE_MM.tolist()), atol=0.02)


def test_a_marker_seen_in_too_few_frames_or_beside_another_is_left_out():
    rng = np.random.default_rng(2)
    frames = frames_of(rng, 100, moving=False)
    for rows in frames[:20]:  # the fourth marker hidden in a fifth of the frames (found only when seen first)
        rows[:] = [r for r in rows if abs(r[1] - 30.0) > 1]
    frames = frames[20:] + frames[:20]
    assert len(static_markers(frames)) == 3
    twin = (FIXTURE_MM[0] + 2.0).tolist()
    twins = [rows + [twin] for rows in frames_of(rng, 50, moving=False)]
    kept = static_markers(twins)  # a marker 3.5 mm from another: neither could be told apart later
    assert len(kept) == 3 and min(np.linalg.norm(np.array(kept) - FIXTURE_MM[0], axis=1)) > 50


def test_the_offset_is_the_median_of_the_markers_found_and_skips_the_pointers_rows():
    reference = FixtureReference(tuple(map(tuple, FIXTURE_MM.tolist())), 1)
    shift = np.array([0.1, -0.3, 0.8])
    rows = (FIXTURE_MM + shift).tolist()
    offset, found = fixture_offset_mm(reference, rows)
    assert found == 4 and np.allclose(offset, shift)
    rows[3] = [v + 4.0 for v in rows[3]]  # one marker knocked 7 mm: not found; or, nearer, outvoted
    offset, found = fixture_offset_mm(reference, rows)
    assert found == 3 and np.allclose(offset, shift)
    intruder = (FIXTURE_MM[0] + [1.0, 0.0, 0.0]).tolist()  # the pointer's marker beside a fixture marker
    offset, found = fixture_offset_mm(reference, [*rows, intruder])
    assert found == 2 and offset is None  # two rows near one reference marker: it is not counted
    offset, found = fixture_offset_mm(reference, [*rows, intruder], skip={4})
    assert found == 3 and np.allclose(offset, shift)


def test_the_correction_follows_the_bars_drift_and_restarts_on_a_step():
    rng = np.random.default_rng(3)
    check = DriftCheck(reference_frames=120, average_frames=600)
    taken = [check.observe(rows, time_ns=5) for rows in frames_of(rng, 120)]
    assert taken == [False] * 119 + [True] and check.reference.taken_time_ns == 5
    assert np.linalg.norm(check.offset_mm) < 0.01  # the frames it was taken from: their mean offset is none
    for rows in frames_of(rng, 600):
        check.observe(rows)
    assert np.linalg.norm(check.offset_mm) < 0.01 and check.steps == 0  # 0.05 mm noise averaged over 600 frames
    step = np.array([0.05, 0.2, -0.5])  # the bar warmed between two acquisitions
    for rows in frames_of(rng, 30, offset=step):
        check.observe(rows)
    assert check.steps == 1
    assert np.allclose(check.offset_mm, step, atol=0.03)
    for rows in frames_of(rng, 600, offset=step):
        check.observe(rows)
    assert np.allclose(check.offset_mm, step, atol=0.01) and check.steps == 1


def test_a_retake_forgets_the_reference_at_the_next_frame():
    rng = np.random.default_rng(4)
    check = DriftCheck(reference_frames=60)
    for rows in frames_of(rng, 80):
        check.observe(rows, time_ns=1)
    first = check.reference
    check.retake()
    assert check.reference is first  # nothing changes until a frame comes
    check.observe(frames_of(rng, 1, offset=(0.0, 0.0, 0.7))[0], time_ns=2)
    assert check.reference is None and check.offset_mm is None
    for rows in frames_of(rng, 60, offset=(0.0, 0.0, 0.7)):
        check.observe(rows, time_ns=3)
    assert check.reference.taken_time_ns == 3 and check.reference.reference_id != first.reference_id


def test_no_reference_is_taken_from_a_frame_with_nothing_static():
    rng = np.random.default_rng(5)
    check = DriftCheck(reference_frames=50)
    moving = [[[float(k), 0.0, 0.0], [0.0, float(2 * k), 0.0], [0.0, 0.0, float(3 * k)]] for k in range(100)]
    assert not any(check.observe(rows) for rows in moving)
    assert check.reference is None
    assert any(check.observe(rows) for rows in frames_of(rng, 50))


def test_a_stored_reference_reads_back_and_a_damaged_one_is_refused():
    reference = FixtureReference(tuple(map(tuple, FIXTURE_MM.tolist())), 42)
    assert FixtureReference.from_dict(reference.to_dict()) == reference
    damaged = [{}, [], {"format": 2}, {**reference.to_dict(), "markers_mocap_mm": FIXTURE_MM[:2].tolist()},
               {**reference.to_dict(), "markers_mocap_mm": [[1.0, 2.0, float("nan")]] * 3},
               {**reference.to_dict(), "markers_mocap_mm": [[1.0, 2.0]] * 3},
               {**reference.to_dict(), "taken_time_ns": "yesterday"}]
    for data in damaged:
        with pytest.raises(ValueError):
            FixtureReference.from_dict(data)
