"""Gateway transfer clients against the simulated controller, over real FTP and TCP on loopback."""
import socket
import threading
import time

import numpy as np
import pytest

from pbdcell.robot import ftp_client, records
from pbdcell.robot.ftp_client import TransferError
from pbdcell.robot.interlock import Interlock
from pbdcell.robot.plan_records import encode_stream, plan_to_records
from pbdcell.robot.sim_controller import FTP_PASSWORD, FTP_USER
from pbdcell.robot.stream_client import StreamClient
from robot_plans import many_moves_plan, s_seam_path, s_seam_plan
from tests.links import DroppingProxy


def wait_for_state(states: list, state: str, runner: threading.Thread | None = None) -> None:
    """Until the client has emitted `state` (and, with `runner`, failing if its thread ends first)."""
    pause = threading.Event()
    while not any(s["state"] == state for s in list(states)):
        assert runner is None or runner.is_alive()
        pause.wait(0.02)


def armed() -> Interlock:
    interlock = Interlock()
    interlock.declare_cell_clear()
    interlock.arm()
    return interlock


class Executions:
    """Collects the controller's 'executed' events (across controller instances)."""

    def __init__(self):
        self.seqs: list[int] = []
        self.reached = {}
        self.lock = threading.Lock()

    def __call__(self, message):
        if message["event"] == "executed":
            with self.lock:
                self.seqs.append(message["seq"])
                for seq, flag in list(self.reached.items()):
                    if message["seq"] >= seq:
                        flag.set()

    def when(self, seq: int) -> threading.Event:
        """An event set once move `seq` has been executed (already set if it has)."""
        flag = threading.Event()
        with self.lock:
            self.reached[seq] = flag
            if self.seqs and max(self.seqs) >= seq:
                flag.set()
        return flag


def test_socket_stream_of_the_s_seam(tmp_path, make_sim):
    states = []
    plan = s_seam_plan()
    with make_sim(tmp_path) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), armed(), on_event=states.append)
        assert client.run() == "done"
        pen = sim.pen_trace()
    assert [s["state"] for s in states][:2] == ["connected", "program_loaded"]
    assert [s["executed"] for s in states if s["state"] == "executing"] == list(range(1, len(plan["moves"]) + 1))
    assert states[-1] == {"state": "done", "transport": "socket", "count": len(plan["moves"])}
    assert s_seam_path().distance_to(pen).max() < 0.01


def test_socket_stream_survives_a_dropped_link_and_a_controller_restart(tmp_path, make_sim):
    plan = many_moves_plan(40)
    executions = Executions()
    states = []
    sim = make_sim(tmp_path, min_move_s=0.01, on_event=executions).start()
    tcp_port = sim.tcp_port
    proxy = DroppingProxy(tcp_port)
    client = StreamClient("127.0.0.1", proxy.port, plan_to_records(plan), armed(), on_event=states.append,
                          window=4, reconnect_delay_s=0.05)
    runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
    try:
        drop_at, restart_at = executions.when(10), executions.when(25)
        runner.start()
        assert drop_at.wait(20)
        proxy.drop()                                   # the network cable is pulled
        assert restart_at.wait(20)
        sim.stop()                                     # the controller is switched off ...
        proxy.drop()
        sim = make_sim(tmp_path, tcp_port=tcp_port, min_move_s=0.01, on_event=executions).start()
        runner.join(30)                                # ... and on again, on the same port and UD: root
        assert not runner.is_alive()
    finally:
        proxy.close()
        sim.stop()
    assert states[-1] == {"state": "final", "result": "done"}
    assert executions.seqs == list(range(1, 41))      # every move once, in order
    assert client.connections >= 3
    resumed = [s["resume_after"] for s in states if s["state"] == "program_loaded"]
    assert resumed[0] == 0 and all(r > 0 for r in resumed[1:]) and len(resumed) >= 3


def test_socket_stream_waits_for_the_interlock_and_halts_on_stop(tmp_path, make_sim):
    plan = many_moves_plan(30)
    executions = Executions()
    interlock = Interlock()
    states = []
    with make_sim(tmp_path, min_move_s=0.01, on_event=executions) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), interlock, on_event=states.append)
        runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
        reached = executions.when(5)
        runner.start()
        wait_for_state(states, "waiting")
        assert executions.seqs == []                  # nothing moves before clear + armed
        interlock.declare_cell_clear()
        interlock.arm()
        assert reached.wait(20)
        interlock.request_stop()
        runner.join(20)
    assert states[-1] == {"state": "final", "result": "halted"}
    halted = [s for s in states if s["state"] == "halted"][0]
    assert halted["reason"] == "stopped by command"
    assert 5 <= len(executions.seqs) < 30 and executions.seqs == list(range(1, len(executions.seqs) + 1))


def test_controller_refuses_a_move_out_of_reach(tmp_path, make_sim):
    plan = many_moves_plan(5)
    plan["moves"][3]["to_mm"] = [2500.0, 0.0, 100.0]     # not checked by the gateway here, on purpose
    states = []
    with make_sim(tmp_path) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), armed(), on_event=states.append)
        assert client.run() == "failed"
    error = [s for s in states if s["state"] == "error"][0]
    assert error["seq"] == 4 and error["reason"] == "target out of reach or joint limits"


def test_ftp_run_of_the_s_seam(tmp_path, make_sim):
    states = []
    plan = s_seam_plan()
    with make_sim(tmp_path, plan_name="s_seam") as sim:
        outcome = ftp_client.run_plan_ftp(encode_stream(plan_to_records(plan)), "s_seam", "127.0.0.1", sim.ftp_port,
                                          FTP_USER, FTP_PASSWORD, armed(), on_event=states.append, timeout_s=30)
        pen = sim.pen_trace()
    assert outcome == records.Done(count=len(plan["moves"]))
    assert [s["state"] for s in states] == ["connected", "program_loaded", *["executing"] * len(plan["moves"]), "done"]
    assert not (tmp_path / "pbd" / "s_seam.part").exists() and not (tmp_path / "pbd" / "s_seam.pbd").exists()
    assert s_seam_path().distance_to(pen).max() < 0.01


def test_ftp_run_survives_a_controller_restart(tmp_path, make_sim):
    plan = many_moves_plan(30)
    executions = Executions()
    sim = make_sim(tmp_path, min_move_s=0.01, on_event=executions, plan_name="zigzag").start()
    ftp_port = sim.ftp_port
    outcome = {}
    try:
        reached = executions.when(10)
        ftp_client.upload_plan(encode_stream(plan_to_records(plan)), "zigzag", "127.0.0.1", ftp_port,
                               FTP_USER, FTP_PASSWORD, armed())
        waiter = threading.Thread(target=lambda: outcome.update(result=ftp_client.wait_for_outcome(
            "zigzag", "127.0.0.1", ftp_port, FTP_USER, FTP_PASSWORD, armed(), timeout_s=30)))
        waiter.start()
        assert reached.wait(20)
        sim.stop()
        sim = make_sim(tmp_path, ftp_port=ftp_port, min_move_s=0.01, on_event=executions, plan_name="zigzag").start()
        waiter.join(30)
    finally:
        sim.stop()
    assert outcome["result"] == records.Done(count=30)
    assert executions.seqs == list(range(1, 31))


def test_ftp_refuses_to_start_without_the_interlock(tmp_path, make_sim):
    with make_sim(tmp_path) as sim:
        with pytest.raises(TransferError, match="cell not declared clear"):
            ftp_client.upload_plan(b"", "x", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD, Interlock())


def test_ftp_corrupt_file_is_refused_before_any_motion(tmp_path, make_sim):
    executions = Executions()
    data = bytearray(encode_stream(plan_to_records(s_seam_plan())))
    data[40] = ord("9") if data[40] != ord("9") else ord("8")
    with make_sim(tmp_path, on_event=executions, plan_name="bad") as sim:
        outcome = ftp_client.run_plan_ftp(bytes(data), "bad", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD,
                                          armed(), timeout_s=30)
    assert isinstance(outcome, records.Error) and executions.seqs == []


def test_trace_files(tmp_path, make_sim):
    with make_sim(tmp_path / "ud") as sim:
        StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(s_seam_plan()), armed()).run()
        sim.write_trace(tmp_path / "trace.csv")
        sim.write_trace(tmp_path / "trace.json")
    rows = (tmp_path / "trace.csv").read_text().splitlines()
    assert rows[0] == "t_s,x_mm,y_mm,z_mm,process,seq"
    values = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    on = values[:, 4] == 1
    assert s_seam_path().distance_to(values[on, 1:4]).max() < 0.01
    assert np.all(np.diff(values[:, 0]) >= 0)


def test_ftp_run_halts_when_the_interlock_drops(tmp_path, make_sim):
    plan = many_moves_plan(30)
    executions = Executions()
    interlock = armed()
    outcome = {}
    with make_sim(tmp_path, min_move_s=0.02, on_event=executions, plan_name="zz") as sim:
        reached = executions.when(3)
        waiter = threading.Thread(target=lambda: outcome.update(result=ftp_client.run_plan_ftp(
            encode_stream(plan_to_records(plan)), "zz", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD,
            interlock, timeout_s=30)))
        waiter.start()
        assert reached.wait(20)
        interlock.declare_cell_clear(False)           # someone walks in
        waiter.join(30)
    assert isinstance(outcome["result"], records.Halted)
    assert outcome["result"].reason == "stopped by command"
    assert len(executions.seqs) < 30 and executions.seqs == list(range(1, len(executions.seqs) + 1))


def test_lost_link_halts_the_controller(tmp_path, make_sim):
    """The gateway vanishes mid-plan: the controller finishes the move in hand and runs nothing queued."""
    from pbdcell.robot.stream_protocol import StreamSender
    plan = many_moves_plan(20)
    executions = Executions()
    disconnected = threading.Event()
    with make_sim(tmp_path, min_move_s=0.05, on_event=executions) as sim:
        sim.add_listener(lambda m: m["event"] == "disconnected" and disconnected.set())
        sender = StreamSender(plan_to_records(plan), window=10)
        with socket.create_connection(("127.0.0.1", sim.tcp_port)) as link:
            link.sendall(sender.connection_made())
            sender.receive_data(link.recv(4096))           # READY
            link.sendall(sender.data_to_send())            # the moves the window allows
            link.settimeout(5.0)
            while not executions.when(1).is_set():         # answer the gates (GO) until move 1 runs
                sender.receive_data(link.recv(4096))
                link.sendall(sender.data_to_send())
            assert executions.when(1).wait(10)
        assert disconnected.wait(10)
        executed_at_drop = len(executions.seqs)
        threading.Event().wait(0.3)                        # time for six more moves, were it running
        assert len(executions.seqs) == executed_at_drop <= 3
        assert sim.status()["last_executed"] == executed_at_drop


def test_stop_while_the_controller_is_down_ends_the_run(tmp_path, make_sim):
    plan = many_moves_plan(30)
    executions = Executions()
    interlock = armed()
    states = []
    sim = make_sim(tmp_path, min_move_s=0.02, on_event=executions).start()
    client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), interlock, on_event=states.append,
                          reconnect_delay_s=0.05)
    runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
    try:
        reached = executions.when(3)
        runner.start()
        assert reached.wait(20)
        sim.stop()                                     # the controller goes away ...
        interlock.request_stop()                       # ... and the operator presses stop
        runner.join(10)
        assert not runner.is_alive()
    finally:
        sim.stop()
    assert states[-1] == {"state": "final", "result": "halted"}
    assert states[-2]["reason"] == "stop requested while the link was down"


def test_hold_suspends_the_program_and_start_resumes_it(tmp_path, make_sim):
    plan = many_moves_plan(20)
    executions = Executions()
    states = []
    with make_sim(tmp_path, min_move_s=0.01, on_event=executions) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), armed(), on_event=states.append)
        runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
        reached = executions.when(4)
        runner.start()
        assert reached.wait(20)
        sim.hold()
        held_at = len(executions.seqs)
        threading.Event().wait(0.3)                    # time for many moves, were it running
        assert len(executions.seqs) <= held_at + 1     # at most the statement in hand finishes
        still = len(executions.seqs)
        threading.Event().wait(0.2)
        assert len(executions.seqs) == still
        sim.release_hold()
        runner.join(30)
    assert states[-1] == {"state": "final", "result": "done"}
    assert executions.seqs == list(range(1, 21))


def test_a_program_paused_on_the_controller_is_reported_and_stop_still_ends_the_run(tmp_path, make_sim):
    """A motion alarm pauses the program with its link open and nothing more said: the gateway says the
    controller stalled (once), and a Stop ends the run, halted and unconfirmed, instead of waiting forever."""
    plan = many_moves_plan(12)
    executions = Executions()
    interlock = armed()
    states = []
    with make_sim(tmp_path, min_move_s=0.01, on_event=executions, motion_alarm_moves=[6]) as sim:
        client = StreamClient("127.0.0.1", sim.tcp_port, plan_to_records(plan), interlock, on_event=states.append)
        # the bound of a move here is seconds (its length at its speed, twice, and a margin): shortened
        # so the test need not wait for it; what is tested is what happens once it is passed
        client.silence_bounds_s = [0.5] * len(client.silence_bounds_s)
        client.stop_confirm_s = 0.5
        runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
        runner.start()
        wait_for_state(states, "stalled", runner)
        assert sim.paused and "motion alarm at move 6" in sim.paused[0]
        time.sleep(1.0)                                # still silent: said once, the run goes on waiting
        assert runner.is_alive() and [s["state"] for s in states].count("stalled") == 1
        interlock.request_stop()
        runner.join(10)
        assert not runner.is_alive()
    assert executions.seqs == [1, 2, 3, 4, 5]
    stall = [s for s in states if s["state"] == "stalled"][0]
    assert stall["seq"] == 6 and stall["silent_s"] >= 0.5
    halted = [s for s in states if s["state"] == "halted"][-1]
    assert halted["confirmed"] is False and halted["last_executed"] == 5
    assert halted["reason"].startswith("stop not confirmed: the controller has sent nothing")
    assert states[-1] == {"state": "final", "result": "halted"}


def test_silence_bounds_follow_the_plan():
    from pbdcell.robot.move_time import MARGIN_S, REACH_MM, SLACK_FACTOR, at_override, silence_bounds_s

    plan = many_moves_plan(4)
    moves = [r for r in plan_to_records(plan) if isinstance(r, records.Move)]
    bounds = silence_bounds_s(moves)
    first_speed = moves[0].speed_um_s / 1000.0
    assert bounds[0] == pytest.approx(SLACK_FACTOR * REACH_MM / first_speed + MARGIN_S)  # starts anywhere
    for previous, move, bound in zip(moves, moves[1:], bounds[1:]):
        length_mm = float(np.linalg.norm(np.subtract(move.to_um, previous.to_um))) / 1000.0
        assert bound == pytest.approx(SLACK_FACTOR * length_mm / (move.speed_um_s / 1000.0) + MARGIN_S)
    assert at_override(bounds[1], 50) == pytest.approx(2 * bounds[1])


def test_ftp_a_program_paused_on_the_controller_is_reported_and_stop_still_ends_the_run(tmp_path, make_sim):
    plan = many_moves_plan(12)
    executions = Executions()
    interlock = armed()
    states, outcome = [], {}
    with make_sim(tmp_path, min_move_s=0.02, on_event=executions, plan_name="zz", motion_alarm_moves=[4]) as sim:
        waiter = threading.Thread(target=lambda: outcome.update(result=ftp_client.run_plan_ftp(
            encode_stream(plan_to_records(plan)), "zz", "127.0.0.1", sim.ftp_port, FTP_USER, FTP_PASSWORD,
            interlock, on_event=states.append, timeout_s=60, silence_bounds_s=[1.0] * 12)))
        waiter.start()
        wait_for_state(states, "stalled", waiter)
        assert sim.paused and "motion alarm at move 4" in sim.paused[0]
        interlock.request_stop()
        waiter.join(20)
        assert not waiter.is_alive()
    assert executions.seqs == [1, 2, 3]
    assert [s["state"] for s in states].count("stalled") == 1
    halted = states[-1]
    assert halted["state"] == "halted" and halted["confirmed"] is False and halted["last_executed"] == 3
    assert isinstance(outcome["result"], records.Halted) and outcome["result"].last_executed == 3


def test_the_silence_watch_says_stalled_once_and_gives_up_on_an_unanswered_stop():
    from pbdcell.robot.move_time import SilenceWatch

    watch = SilenceWatch([10.0, 20.0], now=0.0, stop_confirm_s=5.0)
    assert watch.check(9.0, executed=0) is None
    assert watch.check(10.5, executed=0) == "stalled" and watch.silent_s == 10.5 and watch.bound_s == 10.0
    assert watch.check(30.0, executed=0) is None                  # said once; no stop: the wait goes on
    watch.stop_sent(31.0)
    assert watch.check(35.0, executed=0) is None                  # 4 s after the stop
    assert watch.check(36.5, executed=0) == "unconfirmed"
    watch.heard(40.0)                                             # it spoke again: a new silence
    assert watch.check(55.0, executed=1) is None                  # move 2's bound is 20 s
    assert watch.check(61.0, executed=1) == "stalled"
    assert watch.check(65.0, executed=1) is None                  # the stop is old, the stall is new: 5 s more
    assert watch.check(66.5, executed=1) == "unconfirmed"
    slow = SilenceWatch([10.0], now=0.0)
    assert slow.check(15.0, executed=0, override_percent=50) is None      # at half speed the bound is 20 s
    assert slow.check(21.0, executed=0, override_percent=50) == "stalled"
    assert SilenceWatch([], now=0.0).check(1e6, executed=0) is None       # no moves: no verdict


class RecordingBus:
    """What SimRobotBus needs of a service: publishers, whose messages are kept here by topic."""

    def __init__(self):
        self.sent: dict[str, list] = {}

    def publisher(self, topic, **_options):
        sent = self.sent.setdefault(topic.key.rsplit("/", 1)[-1], [])
        return type("Publisher", (), {"send": lambda _self, message: sent.append(message)})()


def test_the_pen_trace_of_a_run_resumed_after_a_dropped_link_has_every_move(tmp_path, make_sim):
    """A dropped link resumes the same run (READY with the last move executed): the run's pen trace
    counts and draws its moves from the first, not from the resume."""
    from pbdcell.robot.sim_robot_bus import SimRobotBus

    plan = many_moves_plan(30)
    executions, bus = Executions(), RecordingBus()
    with make_sim(tmp_path, min_move_s=0.01, on_event=executions) as sim:
        SimRobotBus(bus, sim)
        proxy = DroppingProxy(sim.tcp_port)
        states = []
        client = StreamClient("127.0.0.1", proxy.port, plan_to_records(plan), armed(), on_event=states.append,
                              window=4, reconnect_delay_s=0.05)
        runner = threading.Thread(target=lambda: states.append({"state": "final", "result": client.run()}))
        try:
            drop_at = executions.when(10)
            runner.start()
            assert drop_at.wait(20)
            proxy.drop()
            runner.join(30)
            assert not runner.is_alive()
        finally:
            proxy.close()
        whole = sim.trace(0.01)["p_mm"]  # the tool path since the controller started: this run's
    assert states[-1] == {"state": "final", "result": "done"}
    assert [s["resume_after"] for s in states if s["state"] == "program_loaded"][1] > 0  # it did resume
    (trace,) = bus.sent["pen_trace"]
    assert trace["moves"] == len(plan["moves"])
    assert len(trace["path_mm"]) == len(whole) > 100
