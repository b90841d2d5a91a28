"""pyproject.toml lists every package, so a regular (non-editable) install carries all of them."""

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+; CI runs 3.11

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "dgmc_drake").rglob("__init__.py")}
    assert set(config["packages"]) == on_disk | {"dgmc_drake.programs", "dgmc_drake.scenes", "dgmc_drake.tutorials"}
    assert config["package-dir"]["dgmc_drake.programs"] == "programs"
    assert config["package-dir"]["dgmc_drake.scenes"] == "scenes"
    assert config["package-dir"]["dgmc_drake.tutorials"] == "tutorials"
    stored = {path.suffix for path in (ROOT / "tutorials" / "data").iterdir() if path.is_file()}
    assert stored == {".json"} and "data/*.json" in config["package-data"]["dgmc_drake.tutorials"]
    data = config["package-data"]["dgmc_drake.scenes"]
    shipped = {path.suffix for path in (ROOT / "scenes").iterdir() if path.is_file() and path.suffix != ".py"}
    assert shipped <= {pattern.lstrip("*") for pattern in data}
    libraries = ROOT / "dgmc_drake" / "planning" / "libraries"
    shipped = {path.suffix for path in libraries.iterdir() if path.is_file() and path.suffix != ".py"}
    assert shipped == {".json"} and shipped <= {
        p.lstrip("*") for p in config["package-data"]["dgmc_drake.planning.libraries"]
    }
    native = {path.suffix for path in (ROOT / "programs" / "native").iterdir() if path.is_file()}
    assert native == {".cpp"} and "native/*.cpp" in config["package-data"]["dgmc_drake.programs"]


def test_shipped_primitive_libraries_match_the_default_models():
    """A change to a default planning model (or its library settings) must come with rebuilt shipped
    libraries (`python -m dgmc_drake.planning.libraries`): otherwise a fresh machine rebuilds them."""
    import json

    from dgmc_drake.planning import CarModel, HelicopterModel, PointMassModel, library_key
    from dgmc_drake.planning.libraries import FOLDER, SETTINGS

    for model in (PointMassModel(), CarModel(), HelicopterModel()):
        stored = json.loads((FOLDER / f"{model.name}.json").read_text())
        expected = library_key(
            model, SETTINGS["coasting_steps"], SETTINGS["coasting_levels"], SETTINGS["seeds"], SETTINGS["solver"]
        )
        assert stored["key"] == expected, (
            f"{model.name}.json is stale: rebuild with python -m dgmc_drake.planning.libraries {model.name}"
        )
        assert not stored["failed"]
