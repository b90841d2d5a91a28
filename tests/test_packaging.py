"""pyproject.toml lists every package, so a regular (non-editable) install carries all of them."""

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+; CI runs 3.11

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "dgmc_drake").rglob("__init__.py")}
    assert set(config["packages"]) == on_disk | {"dgmc_drake.programs"}
    assert config["package-dir"]["dgmc_drake.programs"] == "programs"
