"""pyproject.toml lists every package, so a regular (non-editable) install carries all of them."""

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+; CI runs 3.11

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "dgmc_drake").rglob("__init__.py")}
    assert set(config["packages"]) == on_disk | {"dgmc_drake.programs", "dgmc_drake.scenes"}
    assert config["package-dir"]["dgmc_drake.programs"] == "programs"
    assert config["package-dir"]["dgmc_drake.scenes"] == "scenes"
    data = config["package-data"]["dgmc_drake.scenes"]
    shipped = {path.suffix for path in (ROOT / "scenes").iterdir() if path.is_file() and path.suffix != ".py"}
    assert shipped <= {pattern.lstrip("*") for pattern in data}
