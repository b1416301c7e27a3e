"""The arc sequence of pdl2/pbd_lib.pdl, run by the interpreter in the simulated controller, with the
simulated power source on the cell's wiring, over the real socket and FTP transfers.

The two-seam demonstration (a fillet and a lap seam, planned from a synthetic demonstration)
is welded; faults are injected in the power source (ignition failures, an arc loss, a HOLD).
"""
import threading

import numpy as np
import pytest

from pbdcell.robot import ftp_client, records
from pbdcell.robot.interlock import Interlock
from pbdcell.robot.plan_records import encode_stream, plan_to_records, seam_numbers
from pbdcell.robot.sim_controller import FTP_PASSWORD, FTP_USER, SimController
from pbdcell.robot.stream_client import StreamClient
from pbdcell.simulation.power_source import PowerSourceFaults
from pbdcell.welding.coverage import weld_coverage
from pbdcell.welding.wiring import load_wiring
from tests.welding.weld_plans import two_seam_plan

WIRING = load_wiring()
STEP_S = 0.002          # the simulated controller's interpolation step (IPO_STEP_S)


@pytest.fixture(scope="module")
def two_seams():
    return two_seam_plan()


def armed() -> Interlock:
    interlock = Interlock()
    interlock.declare_cell_clear(True)
    interlock.arm()
    return interlock


def run_socket(sim, plan, events=None):
    client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan, seam_records=True), armed(),
                          on_event=(events.append if events is not None else None))
    return client.run()


def signal_times(sim, index, value):
    return [e["t_s"] for e in sim.io_log if e["signal"] == f"$DOUT[{index}]" and e["value"] is value]


def weld_moves_by_seam(moves):
    by_seam: dict[int, list] = {}
    for move in moves:
        if move["process"]:
            by_seam.setdefault(move["seam_number"], []).append(move)
    return by_seam


def numbered(sim, plan):
    """The executed moves with the seam number of the plan move each one ran (by seq)."""
    numbers = seam_numbers(plan)
    moves = sim.executed_moves()
    for move in moves:
        move["seam_number"] = numbers.get(plan["moves"][move["seq"] - 1].get("seam"), 0)
    return moves


def check_full_sequence(sim, plan, retried=()):
    report = sim.weld_report()
    moves = numbered(sim, plan)
    gas_on, gas_off = signal_times(sim, WIRING.gas_dout, True), signal_times(sim, WIRING.gas_dout, False)
    arc_off = signal_times(sim, WIRING.arc_dout, False)
    seams = {s["id"]: s for s in plan["seams"]}
    schedules = plan["schedules"]
    for number, beads in enumerate([[b for b in report["beads"] if b["seam"] == n] for n in (1, 2)], start=1):
        (bead,) = beads
        assert bead["ended"] == "arc off" and bead["shielded"]
        seam_moves = weld_moves_by_seam(moves)[number]
        first, last = seam_moves[0], seam_moves[-1]
        before = moves[moves.index(first) - 1]
        # At rest on the seam start from before the gas until the arc is established; no weld move before it.
        gas = max(t for t in gas_on if t <= bead["t_on_s"])
        assert before["t_end_s"] <= gas < bead["t_on_s"] <= first["t_start_s"]
        assert np.allclose(before["to_mm"], first["start_mm"], atol=1e-9)
        schedule = schedules[seams[f"seam-{number}"]["weld"]["schedule"]]
        if number in retried:     # the gas stays on through the retries: more than the pre-flow
            assert bead["pre_flow_s"] > schedule["pre_flow_s"]
        else:
            assert bead["pre_flow_s"] == pytest.approx(schedule["pre_flow_s"], abs=1e-6)
        # No stop inside the seam: every weld move but the last is blended and the next starts at once.
        for move, following in zip(seam_moves, seam_moves[1:]):
            assert move["fly"] and following["t_start_s"] == pytest.approx(move["t_end_s"], abs=1e-9)
        assert not last["fly"]
        # Crater fill, arc off, burnback and post-flow at rest on the seam end, then the retract.
        off = min(t for t in arc_off if t >= last["t_end_s"])
        shut = min(t for t in gas_off if t >= off)
        retract = moves[moves.index(last) + 1]
        assert off - last["t_end_s"] == pytest.approx(schedule["crater"]["time_s"], abs=1e-6)
        assert shut - off == pytest.approx(schedule["burnback_s"] + schedule["post_flow_s"], abs=1e-6)
        assert retract["t_start_s"] >= shut and not retract["process"]
        assert bead["t_off_s"] == pytest.approx(off, abs=1e-9)
    coverage = weld_coverage(plan, report["beads"], tolerance_mm=1.0)
    for seam in coverage:
        assert seam.welded_end_to_end, seam.as_dict()
        assert seam.missing_start_mm <= 1.0 and seam.missing_end_mm <= 1.0 and seam.gaps_mm == []
        assert seam.stray_mm == 0.0
    return report, coverage


def with_start_points(sim):
    """executed_moves() with where each move started (the end of the one before)."""
    original = sim.executed_moves

    def moves():
        out = original()
        start = None
        for move in out:
            move["start_mm"] = start if start is not None else move["to_mm"]
            start = move["to_mm"]
        return out
    sim.executed_moves = moves
    return sim


def test_the_two_seam_demo_is_welded_with_the_full_sequence(tmp_path, two_seams):
    with with_start_points(SimController(tmp_path)) as sim:
        assert run_socket(sim, two_seams) == "done"
        report, coverage = check_full_sequence(sim, two_seams)
    assert [i["established"] for i in report["ignitions"]] == [True, True]
    assert [c.restarts for c in coverage] == [0, 0]
    # The schedule each seam was welded with is what the seam record said (manual: wire feed, voltage).
    seam_1 = two_seams["schedules"][two_seams["seams"][0]["weld"]["schedule"]]
    assert report["beads"][0]["schedule"]["wire_feed_mm_min"] == round(seam_1["wire_feed_m_min"] * 1000)
    assert report["beads"][0]["schedule"]["voltage_mv"] == round(seam_1["voltage_v"] * 1000)


def test_the_ftp_transfer_welds_the_same(tmp_path, two_seams):
    with with_start_points(SimController(tmp_path, transport="ftp")) as sim:
        data = encode_stream(plan_to_records(two_seams, seam_records=True))
        outcome = ftp_client.run_plan_ftp(data, "pbdplan", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD,
                                          armed())
        assert isinstance(outcome, records.Done)
        check_full_sequence(sim, two_seams)


def test_an_ignition_failure_retries_then_faults_naming_the_seam_and_nothing_moves(tmp_path, two_seams):
    events = []
    faults = PowerSourceFaults.parse(["2:all"])
    with SimController(tmp_path, power_faults=faults) as sim:
        assert run_socket(sim, two_seams, events) == "failed"
        report = sim.weld_report()
        moves = numbered(sim, two_seams)
    (error,) = [e for e in events if e["state"] == "error"]
    first_of_seam_2 = next(i for i, m in enumerate(two_seams["moves"]) if m.get("seam") == "seam-2")
    assert error["seq"] == first_of_seam_2 + 1 and "did not ignite" in error["reason"]
    tries = [i for i in report["ignitions"] if i["seam"] == 2]
    assert len(tries) == WIRING.ignition_tries and not any(i["established"] for i in tries)
    # Nothing moved once the sequence of seam 2 began: the last move executed is its approach.
    assert moves[-1]["seq"] == first_of_seam_2 and not moves[-1]["process"]
    assert moves[-1]["t_end_s"] <= tries[0]["t_s"]
    assert [b["seam"] for b in report["beads"]] == [1]
    # The arc and the gas are off at the end.
    assert not sim._outputs[("DOUT", WIRING.arc_dout)] and not sim._outputs[("DOUT", WIRING.gas_dout)]


def test_an_ignition_that_fails_once_is_retried_and_the_seam_is_welded(tmp_path, two_seams):
    with with_start_points(SimController(tmp_path, power_faults=PowerSourceFaults.parse(["1:1"]))) as sim:
        assert run_socket(sim, two_seams) == "done"
        report, _ = check_full_sequence(sim, two_seams, retried=(1,))
    assert [i["established"] for i in report["ignitions"] if i["seam"] == 1] == [False, True]


def test_an_arc_loss_stops_the_arm_drops_the_output_in_one_step_and_the_restart_leaves_no_gap(tmp_path, two_seams):
    faults = PowerSourceFaults.parse([], ["1@40"])
    with SimController(tmp_path, power_faults=faults) as sim:
        assert run_socket(sim, two_seams) == "done"
        report = sim.weld_report()
        moves = sim.executed_moves()
    lost, restarted = report["beads"][0], report["beads"][1]
    assert lost["ended"] == "arc lost" and lost["length_mm"] == pytest.approx(40.0, abs=0.01)
    assert restarted["seam"] == 1 and restarted["ended"] == "arc off"
    # The torch output went low within one interpolation step of the loss, and the arm stopped there.
    (stop,) = report["stops"]
    drop = min(t for t in signal_times(sim, WIRING.arc_dout, False) if t >= lost["t_off_s"])
    assert 0 <= drop - lost["t_off_s"] <= STEP_S + 1e-9
    speed = max(m["speed_mm_s"] for m in moves if m["process"])
    assert np.linalg.norm(np.subtract(stop["position_mm"], lost["points_mm"][-1])) <= speed * STEP_S + 1e-6
    cut = next(m for m in moves if m.get("cut"))
    assert cut["to_mm"] == stop["position_mm"]
    # The restart backed up by the overlap along the seam, then welded on: no gap, end to end.
    seam_1 = weld_coverage(two_seams, report["beads"], tolerance_mm=1.0)[0]
    assert seam_1.restarts == 1 and seam_1.gaps_mm == [] and seam_1.welded_end_to_end, seam_1.as_dict()
    assert seam_1.overlaps_mm[0] == pytest.approx(WIRING.restart_overlap_mm, abs=0.05)
    # The arm moved back with the arc off (the only motion without it on the seam).
    back = moves[moves.index(cut) + 1]
    assert not back["process"] and np.linalg.norm(np.subtract(back["to_mm"], cut["to_mm"])) == pytest.approx(
        WIRING.restart_overlap_mm, abs=1e-3)


def test_arc_losses_beyond_the_restarts_fault_the_run(tmp_path, two_seams):
    losses = [f"1@{mm}" for mm in (20, 35, 50)]      # three losses, two restarts allowed
    with SimController(tmp_path, power_faults=PowerSourceFaults.parse([], losses)) as sim:
        events = []
        assert run_socket(sim, two_seams, events) == "failed"
        report = sim.weld_report()
    (error,) = [e for e in events if e["state"] == "error"]
    assert error["reason"] == records.ERROR_REASONS[records.CODE_ARC_LOST]
    assert [b["ended"] for b in report["beads"]] == ["arc lost"] * 3
    assert not sim._outputs[("DOUT", WIRING.arc_dout)] and not sim._outputs[("DOUT", WIRING.gas_dout)]


def test_hold_while_welding_drops_the_output_at_once_and_start_restarts_the_seam(tmp_path, two_seams):
    weld_seqs = [i + 1 for i, m in enumerate(two_seams["moves"]) if m.get("seam") == "seam-1"]
    held = threading.Event()
    with SimController(tmp_path) as sim:
        def on_event(message):
            # HOLD pressed as the third weld move of seam 1 starts; START a moment later.
            if message["event"] == "executing" and message["seq"] == weld_seqs[2] and not held.is_set():
                held.set()
                sim.hold()
                threading.Timer(0.3, sim.release_hold).start()
        sim.add_listener(on_event)
        assert run_socket(sim, two_seams) == "done"
        report = sim.weld_report()
    assert held.is_set()
    first = report["beads"][0]
    # The torch output dropped at the HOLD (the source put the arc out then), mid-seam.
    assert first["ended"] == "arc off" and first["seam"] == 1
    assert first["t_off_s"] in signal_times(sim, WIRING.arc_dout, False)
    assert 1.0 < first["length_mm"] < two_seams["seams"][0]["length_mm"] - 1.0
    seam_1 = weld_coverage(two_seams, report["beads"], tolerance_mm=1.0)[0]
    assert seam_1.restarts == 1 and seam_1.welded_end_to_end, seam_1.as_dict()
    # HOLD came as a short weld move began: the restart backed up into the moves before it.
    assert seam_1.overlaps_mm[0] == pytest.approx(WIRING.restart_overlap_mm, abs=0.05)


# A slow link (the gateway's records reach the program 20 ms late) on a controller running at 1/20 of
# real time: a READ that waits costs controller time, and the arm stands still meanwhile.
SLOW_LINK = dict(link_delay_s=0.02, time_scale=0.05)


def stops_inside_seams(moves):
    """Weld moves of one seam after which the arm stood still before the next (the blend lost)."""
    return [(move["seq"], following["t_start_s"] - move["t_end_s"])
            for move, following in zip(moves, moves[1:])
            if move["process"] and following["process"] and move["seam_number"] == following["seam_number"]
            and following["t_start_s"] > move["t_end_s"] + 1e-9]


def test_on_a_slow_link_answering_each_gate_would_stop_the_arm_inside_the_seams(tmp_path, two_seams):
    """What GO ahead of the gate prevents: each gate waits for a round trip, the arc burning."""
    with SimController(tmp_path, **SLOW_LINK) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(two_seams, seam_records=True), armed(),
                              go_ahead=False)
        assert client.run() == "done"
        moves = numbered(sim, two_seams)
        waits = list(sim.read_waits)
    joins = sum(len(seam) - 1 for seam in weld_moves_by_seam(moves).values())
    stops = stops_inside_seams(moves)
    assert joins > 0 and len(stops) == joins, stops          # at every join of two weld moves
    assert all(gap > 0 for _, gap in stops)
    assert sum(1 for w in waits if w["arc"] == "burning") >= joins


def test_on_a_slow_link_gos_sent_ahead_keep_the_seams_blended_and_welded_end_to_end(tmp_path, two_seams):
    with with_start_points(SimController(tmp_path, **SLOW_LINK)) as sim:
        assert run_socket(sim, two_seams) == "done"
        check_full_sequence(sim, two_seams)              # no stop inside a seam, coverage end to end
        assert stops_inside_seams(numbered(sim, two_seams)) == []
        assert not any(w["arc"] == "burning" for w in sim.read_waits)
        assert sim.read_waits                            # the link was slow: the program did wait, outside the seams


@pytest.mark.parametrize("transport", ["socket", "ftp"])
def test_a_restart_after_an_arc_loss_is_reported_to_the_gateway(tmp_path, two_seams, transport):
    """The RESTART record (kind 22): written by pbd_lib after the move whose arc was lost, before its
    PROGRESS, in the socket and in the status file; the clients turn it into an `arc_restart` event."""
    events = []
    faults = PowerSourceFaults.parse([], ["1@40", "2@30"])
    with SimController(tmp_path, power_faults=faults, transport=transport) as sim:
        if transport == "socket":
            assert run_socket(sim, two_seams, events) == "done"
        else:
            data = encode_stream(plan_to_records(two_seams, seam_records=True))
            outcome = ftp_client.run_plan_ftp(data, "pbdplan", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD,
                                              armed(), on_event=events.append)
            assert isinstance(outcome, records.Done)
        stops = sim.weld_report()["stops"]
    restarts = [e for e in events if e["state"] == "arc_restart"]
    # One per loss, on the move the arm stopped in, each the first restart of its seam.
    assert [(e["seq"], e["restarts"]) for e in restarts] == [(stop["seq"], 1) for stop in stops]
    assert [two_seams["moves"][e["seq"] - 1]["seam"] for e in restarts] == ["seam-1", "seam-2"]
    order = [(e["state"], e.get("seq", e.get("executed"))) for e in events if e["state"] in ("arc_restart", "executing")]
    for restart in restarts:      # reported before that move's progress
        assert order.index(("arc_restart", restart["seq"])) < order.index(("executing", restart["seq"]))


def test_a_resume_after_a_lost_link_backs_up_by_the_overlap_and_leaves_no_gap(tmp_path, two_seams):
    """The link drops while seam 1 burns: the controller halts at its next read (arc and gas off, the arm at
    rest inside the seam); the gateway reconnects and resumes, and the controller strikes again as after an
    arc loss, backed up by the overlap along the seam: no cold start at the stop, and no gap."""
    from tests.links import DroppingProxy

    weld_seqs = [i + 1 for i, m in enumerate(two_seams["moves"]) if m.get("seam") == "seam-1"]
    with SimController(tmp_path) as sim:
        proxy = DroppingProxy(sim.tcp_port)
        dropped = threading.Event()

        def on_event(message):
            # the cable pulled a moment after the first weld move of seam 1 starts (a long one)
            if message["event"] == "executing" and message["seq"] == weld_seqs[0] and not dropped.is_set():
                dropped.set()
                threading.Timer(0.05, proxy.drop).start()
        sim.add_listener(on_event)
        events = []
        client = StreamClient("127.0.0.1", proxy.port, plan_to_records(two_seams, seam_records=True), armed(),
                              on_event=events.append, reconnect_delay_s=0.05)
        try:
            assert client.run() == "done"
        finally:
            proxy.close()
        report = sim.weld_report()
    assert dropped.is_set() and "disconnected" in [e["state"] for e in events]
    assert [e["state"] for e in events].count("program_loaded") == 2      # resumed, not started again
    assert "arc_restart" not in [e["state"] for e in events]               # not one of the seam's restarts
    first = report["beads"][0]
    assert first["seam"] == 1 and 1.0 < first["length_mm"] < two_seams["seams"][0]["length_mm"] - 1.0
    seam_1, seam_2 = weld_coverage(two_seams, report["beads"], tolerance_mm=1.0)
    assert seam_1.gaps_mm == [] and seam_1.welded_end_to_end, seam_1.as_dict()
    assert len(seam_1.overlaps_mm) == 1
    assert seam_1.overlaps_mm[0] == pytest.approx(WIRING.restart_overlap_mm, abs=0.05), seam_1.as_dict()
    assert seam_2.welded_end_to_end and seam_2.gaps_mm == []
