"""Two cells joined by a plant router, on loopback: the production configurations, real routers.

Each cell router runs docker/router/cell-router.json5 with its own secrets (only the `plant`
password shared); the plant router runs what docker/plant/make_plant_config.py writes. The
plant side sees both cells by cell id; each cell's commands come only from its own UI.
tests/docker runs the same with the containers.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import time

import msgpack
import pytest
import zenoh

from pbdcell.bus.config import BusConfig
from tests.acl.conftest import loopback_config, wait_until
from tests.conftest import REPO, free_port, wait_for_port

PLANT_CONFIG = REPO / "docker" / "plant" / "make_plant_config.py"


def start_router(config, port, log_path):
    log = open(log_path, "wb")
    proc = subprocess.Popen([sys.executable, "-m", "pbdcell", "router", "--config", str(config)],
                            stdout=log, stderr=subprocess.STDOUT)
    wait_for_port(port)
    return proc, log


def open_session(endpoint, user, password_file, cell="cell1"):
    conf = BusConfig(cell_id=cell, connect=(endpoint,), user=user,
                     password=password_file.read_text().strip()).zenoh_config_object()
    conf.insert_json5("connect/timeout_ms", "3000")
    conf.insert_json5("connect/exit_on_failure", "true")
    return zenoh.open(conf)


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    work = tmp_path_factory.mktemp("plant")
    procs, cells = [], {}
    try:
        for cell in ("cell1", "cell2"):
            secrets_dir = work / cell
            secrets_dir.mkdir()
            if cell == "cell2":  # the integrator copies the one plant password before make_secrets
                shutil.copy(work / "cell1" / "plant.password", secrets_dir / "plant.password")
            subprocess.run([sys.executable, str(REPO / "docker" / "make_secrets.py"), str(secrets_dir)],
                           check=True, capture_output=True)
            port = free_port()
            endpoint = f"tcp/127.0.0.1:{port}"
            config = work / f"{cell}-router.json5"
            config.write_text(loopback_config(secrets_dir / "router_credentials", endpoint))
            procs.append(start_router(config, port, work / f"{cell}-router.log"))
            cells[cell] = {"endpoint": endpoint, "secrets": secrets_dir}
        assert (work / "cell1" / "ui.password").read_text() != (work / "cell2" / "ui.password").read_text()
        port = free_port()
        made = subprocess.run([sys.executable, str(PLANT_CONFIG), str(work / "plant"),
                               "--cell", cells["cell1"]["endpoint"], "--cell", cells["cell2"]["endpoint"],
                               "--password-file", str(work / "cell1" / "plant.password"),
                               "--listen", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True)
        assert made.returncode == 0, made.stderr
        config = work / "plant" / "plant-router.json5"
        text = config.read_text()
        assert "/run/secrets/plant_credentials" in text
        config.write_text(text.replace("/run/secrets/plant_credentials", str(work / "plant" / "plant_credentials")))
        procs.append(start_router(config, port, work / "plant-router.log"))
        yield {"cells": cells, "endpoint": f"tcp/127.0.0.1:{port}", "password": work / "cell1" / "plant.password"}
    finally:
        for proc, log in procs:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
            log.close()


def cell_session(plant, cell, user):
    info = plant["cells"][cell]
    return open_session(info["endpoint"], user, info["secrets"] / f"{user}.password", cell)


def serve_status(session, cell):
    """A stand-in planner: answers its `status` command with the cell id."""
    def answer(query):
        query.reply(query.key_expr, msgpack.packb({"ok": True, "cell": cell}))
    return session.declare_queryable(f"pbd/{cell}/planner/cmd/status", answer)


def ask(session, key, timeout_s=3.0):
    return [msgpack.unpackb(r.ok.payload.to_bytes()) for r in session.get(key, timeout=timeout_s) if r.ok is not None]


def test_the_plant_side_sees_both_cells_by_cell_id(plant):
    with cell_session(plant, "cell1", "tracker") as t1, cell_session(plant, "cell2", "tracker") as t2:
        watch = subprocess.Popen([sys.executable, "-m", "pbdcell", "watch", "pbd/*/tracker/tip", "-n", "40",
                                  "--connect", plant["endpoint"], "--user", "plant",
                                  "--password-file", str(plant["password"])],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            # The routers link up and propagate the subscription; keep publishing until it is all seen.
            deadline = time.monotonic() + 20
            while watch.poll() is None and time.monotonic() < deadline:
                for session, cell in ((t1, "cell1"), (t2, "cell2")):
                    session.put(f"pbd/{cell}/tracker/tip", msgpack.packb({"cell": cell}))
                time.sleep(0.05)
            out, err = watch.communicate(timeout=10)
        finally:
            if watch.poll() is None:
                watch.kill()
    assert watch.returncode == 0, err
    keys = {line.split('"key": "', 1)[1].split('"', 1)[0] for line in out.splitlines() if '"key"' in line}
    assert keys == {"pbd/cell1/tracker/tip", "pbd/cell2/tracker/tip"}, out[-2000:]


def test_each_cells_commands_come_only_from_its_own_ui(plant):
    with cell_session(plant, "cell1", "planner") as p1, cell_session(plant, "cell2", "planner") as p2, \
            cell_session(plant, "cell1", "ui") as ui1, cell_session(plant, "cell2", "ui") as ui2, \
            open_session(plant["endpoint"], "plant", plant["password"]) as watcher:
        serve_status(p1, "cell1")
        serve_status(p2, "cell2")
        plans = p2.declare_queryable("pbd/cell2/planner/plans",
                                     lambda q: q.reply(q.key_expr, msgpack.packb({"plans": "cell2"})))
        # Positive controls first: each cell's UI commands its own cell, and queries do cross the plant
        # router: a latched value of cell2 is answered to the plant side.
        assert wait_until(lambda: ask(ui1, "pbd/cell1/planner/cmd/status") == [{"ok": True, "cell": "cell1"}], 10)
        # each positive control waits: a session just opened may not be routed yet (a fresh CI run once
        # asked ui2 before its router had cell2's queryable, and got nothing)
        assert wait_until(lambda: ask(ui2, "pbd/cell2/planner/cmd/status") == [{"ok": True, "cell": "cell2"}], 10)
        assert wait_until(lambda: ask(watcher, "pbd/cell2/planner/plans") == [{"plans": "cell2"}], 10)
        # A cell takes nothing in from the plant link, replies included: cells do not see each other.
        assert ask(ui1, "pbd/cell2/planner/plans") == []
        plans.undeclare()
        # Through the plant router, to the other cell: dropped by that cell's router (user `plant`).
        assert ask(ui1, "pbd/cell2/planner/cmd/status") == []
        assert ask(ui2, "pbd/cell1/planner/cmd/status") == []
        assert ask(watcher, "pbd/cell1/planner/cmd/status") == []
        assert ask(watcher, "pbd/cell2/planner/cmd/status") == []


def test_nothing_from_the_plant_side_or_another_cell_reaches_a_cell(plant):
    with cell_session(plant, "cell1", "ui") as ui1, cell_session(plant, "cell2", "tracker") as t2, \
            cell_session(plant, "cell1", "tracker") as t1, \
            open_session(plant["endpoint"], "plant", plant["password"]) as watcher:
        seen = []
        ui1.declare_subscriber("pbd/**", lambda s: seen.append(str(s.key_expr)))
        marker = "pbd/cell1/tracker/tip"
        assert wait_until(lambda: (t1.put(marker, b"x"), marker in seen)[1], 10)
        for _ in range(20):
            watcher.put("pbd/cell1/tracker/tip-spoofed", b"x")
            t2.put("pbd/cell2/tracker/tip", b"x")
            t2.put("pbd/cell1/tracker/from-cell2", b"x")
            time.sleep(0.05)
        t1.put(marker + "-last", b"x")
        assert wait_until(lambda: marker + "-last" in seen, 10)
        assert set(seen) == {marker, marker + "-last"}, set(seen)
