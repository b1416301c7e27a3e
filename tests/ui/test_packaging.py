"""The UI's assets travel with the package."""
import tomllib

from tests.conftest import REPO


def test_the_page_and_its_scripts_ship_as_package_data():
    """Non-editable installs (wheels, the Docker image) only carry files that package-data names."""
    globs = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["pbdcell_ui"]
    static = REPO / "services" / "ui"
    shipped = {p for g in globs for p in static.glob(g) if p.is_file()}
    assert {p for p in (static / "static").rglob("*") if p.is_file()} == shipped
