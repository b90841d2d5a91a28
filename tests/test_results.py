"""The result file: contract keys, JSON conversion, atomic writes."""

import json
import os

import numpy as np
import pytest

from dgmc_drake import results


def minimal_record():
    return {key: None for key in results.RESULT_KEYS}


def test_numpy_values_become_json(tmp_path):
    record = minimal_record() | {
        "time": np.linspace(0, 1, 3),
        "N": np.int64(2),
        "cost": np.float64(np.nan),
        "success": np.bool_(True),
        "configurations": np.eye(3)[None],
    }
    path = tmp_path / "out" / "result.json"
    results.write_result(path, record)
    loaded = results.read_result(path)
    assert loaded["time"] == [0.0, 0.5, 1.0] and loaded["N"] == 2 and loaded["cost"] is None
    assert loaded["success"] is True and loaded["configurations"] == [np.eye(3).tolist()]
    assert path.stat().st_mode & 0o044, "result files are readable by others, as with open()"


def test_missing_keys_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"lacks the keys \['success'"):
        results.write_result(tmp_path / "x.json", {k: v for k, v in minimal_record().items() if k != "success"})
    (tmp_path / "other.json").write_text(json.dumps({"a": 1}))
    with pytest.raises(ValueError, match="not a dgmc result file"):
        results.read_result(tmp_path / "other.json")


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.json"
    results.write_result(path, minimal_record())
    before = path.read_text()
    with pytest.raises(TypeError, match="cannot write a value of type object"):
        results.write_result(path, minimal_record() | {"parameters": object()})
    assert path.read_text() == before
    assert os.listdir(tmp_path) == ["result.json"]
