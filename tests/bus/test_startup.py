"""pbdcell.bus.startup: how every service's main() refuses to start (one named line, an exit code)."""
import pytest

from pbdcell.bus.config import ServiceSettings
from pbdcell.bus.startup import StartupError, open_state, service_main, service_settings
from pbdcell.storage.calibrations import CalibrationStore
from pbdcell.storage.database import EXIT_STATE_UNUSABLE


class Settings(ServiceSettings):
    rate_hz: float = 1.0


def test_a_startup_error_is_one_named_line_and_its_exit_code(capsys):
    @service_main("example")
    def main(argv):
        raise StartupError("the widget is missing", 5)

    assert main([]) == 5
    assert capsys.readouterr().err == "pbdcell example: the widget is missing\n"


def test_other_errors_are_not_startup_errors():
    @service_main("example")
    def main(argv):
        raise ValueError("a bug, not a refusal")

    with pytest.raises(ValueError):
        main([])


def test_settings_from_options_and_a_bad_one_refused_with_2(monkeypatch):
    monkeypatch.delenv("PBD_CONFIG", raising=False)
    settings, bus, args = service_settings("example", Settings, ["--rate-hz", "2.5"])
    assert settings.rate_hz == 2.5 and args["rate_hz"] == "2.5" and bus.cell_id
    with pytest.raises(StartupError) as caught:
        service_settings("example", Settings, ["--rate-hz", "fast"])
    assert caught.value.exit_code == 2 and "--rate-hz 'fast' (command line)" in str(caught.value)


def test_an_unusable_state_directory_is_exit_73(tmp_path):
    (tmp_path / "file").write_text("")  # a file where the database's directory should be
    with pytest.raises(StartupError) as caught:
        open_state(CalibrationStore, tmp_path / "file" / "calibrator.sqlite")
    assert caught.value.exit_code == EXIT_STATE_UNUSABLE and "calibrator.sqlite" in str(caught.value)
    store = open_state(CalibrationStore, tmp_path / "ok" / "calibrator.sqlite")
    assert store.current() is None
