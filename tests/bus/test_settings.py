"""The typed settings layer: file, environment and options checked alike, errors naming key and source."""
import re

import pytest

from pbdcell.bus.config import ConfigError, load_bus_config, load_settings
from pbdcell.robot import safety
from pbdcell.robot.sim_controller import SimController
from pbdcell_calibrator import main as calibrator
from pbdcell_capture import main as capture
from pbdcell_planner import main as planner
from pbdcell_robot_gateway import main as gateway
from pbdcell_robot_gateway.main import GatewaySettings
from pbdcell_tracker import main as tracker
from pbdcell_ui import main as ui
from tests.bus.settings_docs import DOC, rendered, service_settings

SERVICES = {"capture": capture, "tracker": tracker, "calibrator": calibrator, "planner": planner,
            "robot-gateway": gateway, "ui": ui}


def config_file(tmp_path, text: str, name: str = "cell.toml") -> dict:
    path = tmp_path / name
    path.write_text(text)
    return {"PBD_CONFIG": str(path)}


@pytest.mark.parametrize("table, key, problem", [
    ('tcp_port = "not a port"', "tcp_port", "valid integer"),
    ('max_speed_mm_s = "fast"', "max_speed_mm_s", "valid number"),
    ("tcp_port = 70000", "tcp_port", "less than or equal to 65535"),
    ("max_process_speed_mm_s = -1.0", "max_process_speed_mm_s", "greater than 0"),
    ("max_speed_mm_s = nan", "max_speed_mm_s", "finite"),
    ("workspace_max_mm = [1.0, 2.0]", "workspace_max_mm", "item 3 is missing"),
    ('workspace_min_mm = [0.0, "x", 0.0]', "workspace_min_mm", "item 2"),
    ('transport = "carrier pigeon"', "transport", "'socket' or 'ftp'"),
    ("unicast = 3", None, "unknown robot-gateway setting unicast"),
])
def test_a_bad_value_in_the_file_names_the_key_and_the_file(tmp_path, table, key, problem):
    env = config_file(tmp_path, f"[robot-gateway]\n{table}\n")
    with pytest.raises(ConfigError) as caught:
        load_settings(GatewaySettings, "robot-gateway", env)
    message = str(caught.value)
    assert problem in message and "\n" not in message
    assert f"config file {tmp_path / 'cell.toml'} [robot-gateway]" in message
    if key:
        assert message.startswith(f"{key} = ")


@pytest.mark.parametrize("variable, value, problem", [
    ("PBD_ROBOT_GATEWAY_TCP_PORT", "not a port", "valid integer"),
    ("PBD_ROBOT_GATEWAY_FTP_PORT", "0", "greater than or equal to 1"),
    ("PBD_ROBOT_GATEWAY_MAX_SPEED_MM_S", "inf", "finite"),
    ("PBD_ROBOT_GATEWAY_USER_FRAME_IN_BASE", "1,2,3", "item 4 is missing"),
    ("PBD_ROBOT_GATEWAY_CONTROLLER_HOST", "host\nname", "control characters"),
    ("PBD_ROBOT_GATEWAY_PLAN_NAME", "../../etc", "should match pattern"),
])
def test_a_bad_value_in_the_environment_names_the_variable(variable, value, problem):
    with pytest.raises(ConfigError) as caught:
        load_settings(GatewaySettings, "robot-gateway", {variable: value})
    assert str(caught.value).startswith(f"{variable} = {value!r} (environment): ")
    assert problem in str(caught.value)


def test_a_bad_option_is_exit_2_with_one_line_naming_the_option(capsys, monkeypatch):
    monkeypatch.delenv("PBD_CONFIG", raising=False)
    assert gateway.main(["--tcp-port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--tcp-port '0' (command line)" in err, err
    assert capture.main(["--sim-rate-hz", "nan"]) == 2
    assert "--sim-rate-hz 'nan' (command line): Input should be a finite number" in capsys.readouterr().err
    assert tracker.main(["--tolerance-mm", "-1"]) == 2
    assert planner.main(["--commit-period-s", "1e300"]) == 2
    assert calibrator.main(["--cuboid-height-mm", "0"]) == 2
    assert ui.main(["--port", "99999"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_precedence_file_then_environment_then_option(tmp_path):
    env = config_file(tmp_path, "[robot-gateway]\ntcp_port = 6000\nftp_port = 6001\nmax_speed_mm_s = 100\n")
    env.update(PBD_ROBOT_GATEWAY_FTP_PORT="7001", PBD_ROBOT_GATEWAY_MAX_SPEED_MM_S="120")
    settings = load_settings(GatewaySettings, "robot-gateway", env, max_speed_mm_s="130", tcp_port=None)
    assert (settings.tcp_port, settings.ftp_port, settings.max_speed_mm_s) == (6000, 7001, 130.0)
    assert settings.workspace_min_mm == safety.WORKSPACE_MIN_MM


def test_lists_read_comma_separated_from_the_environment_and_as_lists_from_the_file(tmp_path):
    env = config_file(tmp_path, "[robot-gateway]\nworkspace_max_mm = [100, 200, 300]\n")
    assert load_settings(GatewaySettings, "robot-gateway", env).workspace_max_mm == (100.0, 200.0, 300.0)
    env["PBD_ROBOT_GATEWAY_WORKSPACE_MAX_MM"] = "10, 20,30"
    assert load_settings(GatewaySettings, "robot-gateway", env).workspace_max_mm == (10.0, 20.0, 30.0)


def test_checks_across_fields_still_apply():
    with pytest.raises(ConfigError, match="workspace box min .* must be below max"):
        load_settings(GatewaySettings, "robot-gateway", {"PBD_ROBOT_GATEWAY_WORKSPACE_MIN_MM": "700,0,0"})
    with pytest.raises(ConfigError, match="source replay needs replay_file"):
        load_settings(capture.CaptureSettings, "capture", {"PBD_CAPTURE_SOURCE": "replay"})


def test_bus_settings_are_checked_with_their_own_variable_names(tmp_path):
    for env, problem in (({"PBD_ZENOH_CONNECT": "garbage://x"}, "PBD_ZENOH_CONNECT = 'garbage://x' (environment)"),
                         ({"PBD_ZENOH_CONNECT": " , "}, "no Zenoh endpoint"),
                         ({"PBD_CELL_ID": "Bad/Id"}, "cell id"),
                         ({"PBD_ZENOH_PASSWORD_FILE": str(tmp_path / "absent")}, "PBD_ZENOH_PASSWORD_FILE"),
                         (config_file(tmp_path, "[bus]\nlease_ms = 0\n", "a.toml"), "lease_ms = 0 (config file"),
                         (config_file(tmp_path, "[bus\n", "b.toml"), "is not TOML"),
                         (config_file(tmp_path, "bus = 3\n", "c.toml"), "[bus] must be a table")):
        with pytest.raises(ConfigError, match=re.escape(problem)):
            load_bus_config(env)
    with pytest.raises(ConfigError, match=r"--connect \['x'\] \(command line\)"):
        load_bus_config({}, connect=["x"])


def test_a_config_file_that_is_not_utf8_is_a_clear_error(tmp_path):
    (tmp_path / "cell.toml").write_bytes(b"[bus]\ncell_id = \"\xff\"\n")
    with pytest.raises(ConfigError, match="is not TOML"):
        load_bus_config({"PBD_CONFIG": str(tmp_path / "cell.toml")})


def test_every_field_but_secrets_is_an_option():
    classes = service_settings()
    for service, module in SERVICES.items():
        parser_help = _help(module)
        for name, info in classes[service].model_fields.items():
            flag = "--" + name.replace("_", "-")
            secret = isinstance(info.json_schema_extra, dict) and info.json_schema_extra.get("flag") is False
            assert bool(re.search(re.escape(flag) + r"(?![-\w])", parser_help)) != secret, (service, flag)


def _help(module) -> str:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        module.main(["--help"])
    return out.getvalue()


def test_the_settings_tables_in_docs_services_md_are_current():
    text = DOC.read_text()
    assert text == rendered(text), "docs/services.md is stale: python -m tests.bus.settings_docs"
    for service in SERVICES:
        assert f"<!-- settings:{service} -->" in text


def test_one_workspace_for_the_gateway_the_safety_check_and_the_simulated_controller(tmp_path):
    from_gateway = GatewaySettings().limits()
    assert from_gateway == safety.Limits() == SimController(tmp_path).limits
    assert (from_gateway.workspace_min_mm, from_gateway.workspace_max_mm) == (safety.WORKSPACE_MIN_MM,
                                                                             safety.WORKSPACE_MAX_MM)


def test_a_dataclass_style_post_init_still_runs_and_is_a_config_error():
    from pbdcell.bus.config import ServiceSettings

    class Settings(ServiceSettings):
        limit: int = 1

        def __post_init__(self) -> None:
            if self.limit > 5:
                raise ValueError("limit must be at most 5")

    assert load_settings(Settings, "tracker", {}).limit == 1
    with pytest.raises(ConfigError, match="tracker settings: limit must be at most 5"):
        load_settings(Settings, "tracker", {"PBD_TRACKER_LIMIT": "7"})


def test_the_calibrators_session_grid_from_the_environment_and_a_grid_it_cannot_fit_refused():
    from pbdcell_calibrator.main import CalibratorSettings
    assert load_settings(CalibratorSettings, "calibrator", {}).session_grid == (4, 3, 2)
    assert load_settings(CalibratorSettings, "calibrator", {"PBD_CALIBRATOR_SESSION_GRID": "5, 4, 2"}).session_grid == (5, 4, 2)
    for value, problem in (("2,2,2", "8 poses: the fit needs at least 20"), ("4,3", "item 3 is missing"), ("4,x,2", "integer")):
        with pytest.raises(ConfigError) as caught:
            load_settings(CalibratorSettings, "calibrator", {"PBD_CALIBRATOR_SESSION_GRID": value})
        assert str(caught.value).startswith(f"PBD_CALIBRATOR_SESSION_GRID = {value!r} (environment): ")
        assert problem in str(caught.value), str(caught.value)
