"""The README's promises: its Python example runs and prints what it says, and .ci/run runs its test command."""

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


# Drake's symbolic Expressions raise the floating-point "invalid" flag inside numpy's object loops
# (NaN-boxed constants); under pytest numpy reports it. The printed values are what is checked.
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_python_example_runs_and_prints_what_it_claims():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks, "the README has a Python example"
    for block in blocks:
        output = io.StringIO()
        with contextlib.redirect_stdout(output):
            exec(compile(block, "README.md", "exec"), {})
        claimed = [comment.strip() for comment in re.findall(r"print\(.*\)\s*#(.*)", block)]
        printed = [line.strip() for line in output.getvalue().splitlines()]
        assert printed == claimed


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)
    test_command = next(c for c in commands if "pytest" in c)
    assert test_command.endswith("pip install -e '.[test]' && pytest")
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^\s*pip install -e '\.\[test\]'\s*$", ci, flags=re.M)
    assert re.search(r"^\s*pytest\s*$", ci, flags=re.M)


def test_the_limits_table_is_the_limits_module():
    """The README's "Limits" table lists every limit of `dgmc_drake.limits` with its value."""
    from dgmc_drake import limits

    rows = dict(re.findall(r"^\| `([A-Z][A-Z_]+)` \| ([^|]+?) \|", README, flags=re.M))
    units = {"MiB": 1024 * 1024}

    def value(text):
        number, _, unit = text.replace(",", "").partition(" ")
        return float(number) * units.get(unit, 1)

    names = [name for name in vars(limits) if name.isupper()]
    assert names and sorted(rows) == sorted(names)
    for name in names:
        assert value(rows[name]) == getattr(limits, name), name
