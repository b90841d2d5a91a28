"""The README's promises, and its reference pages' under docs/: their Python examples run and print what
they say, .ci/run runs the README's test command, the Limits table is `dgmc_drake.limits`, and every
relative link and image points to an existing file."""

import ast
import contextlib
import io
import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md"] + DOCS  # the README and its reference pages
EXAMPLE_PAGES = [ROOT / "README.md"] + [page for page in DOCS if "```python\n" in page.read_text()]


# Drake's symbolic Expressions raise the floating-point "invalid" flag inside numpy's object loops
# (NaN-boxed constants); under pytest numpy reports it. The printed values are what is checked.
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("page", EXAMPLE_PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_python_example_runs_and_prints_what_it_claims(page):
    text = page.read_text()
    name = page.relative_to(ROOT).as_posix()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, f"{name} has a Python example"
    for block in blocks:
        output = io.StringIO()
        with contextlib.redirect_stdout(output):
            exec(compile(block, name, "exec"), {})
        printed = [line.strip() for line in output.getvalue().splitlines()]
        assert printed == _claimed(block)


def _claimed(block):
    """What a block says it prints: the comment after each print(...) call, on the line the call closes on
    (a call may span lines)."""
    lines = block.splitlines()
    calls = [
        node
        for node in ast.walk(ast.parse(block))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print"
    ]
    claimed = []
    for call in sorted(calls, key=lambda call: (call.end_lineno, call.end_col_offset)):
        comment = re.match(r"\s*#(.*)", lines[call.end_lineno - 1][call.end_col_offset :])
        if comment:
            claimed.append(comment.group(1).strip())
    return claimed


def test_the_reference_pages_have_their_examples():
    """The examples that moved with their sections are still run (a page without one is not collected)."""
    names = {page.name for page in EXAMPLE_PAGES}
    assert {"mechanics_and_vehicles.md", "optimization.md", "control.md", "planning.md"} <= names


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)
    test_command = next(c for c in commands if "pytest" in c)
    assert test_command.endswith("pip install -e '.[test]' && pytest")
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^\s*pip install -e '\.\[test\]'\s*$", ci, flags=re.M)
    assert re.search(r"^\s*pytest\s*$", ci, flags=re.M)


def test_the_limits_table_is_the_limits_module():
    """The "Limits" table (docs/reliability.md, linked from the README) lists every limit of
    `dgmc_drake.limits` with its value."""
    from dgmc_drake import limits

    assert "(docs/reliability.md)" in README
    text = (ROOT / "docs" / "reliability.md").read_text()
    rows = dict(re.findall(r"^\| `([A-Z][A-Z_]+)` \| ([^|]+?) \|", text, flags=re.M))
    units = {"MiB": 1024 * 1024}

    def value(text):
        number, _, unit = text.replace(",", "").partition(" ")
        return float(number) * units.get(unit, 1)

    names = [name for name in vars(limits) if name.isupper()]
    assert names and sorted(rows) == sorted(names)
    for name in names:
        assert value(rows[name]) == getattr(limits, name), name


# ---------------------------------------------------------------------------------------- links
FENCE = re.compile(r"^```.*?^```", flags=re.M | re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _links(page):
    """The link and image targets of a Markdown page, outside its code blocks."""
    return LINK.findall(FENCE.sub("", page.read_text()))


def _anchors(page):
    """GitHub's heading anchors of a page: lower case, punctuation dropped, spaces to hyphens, repeats numbered."""
    seen, anchors = {}, set()
    for heading in re.findall(r"^#{1,6} +(.+?) *#*$", FENCE.sub("", page.read_text()), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        anchors.add(f"{slug}-{seen[slug]}" if slug in seen else slug)
        seen[slug] = seen.get(slug, 0) + 1
    return anchors


def test_every_relative_link_and_image_points_to_an_existing_file():
    """Every relative link and image of the README and docs/*.md resolves to a file of the repository,
    and an anchor, where one is given, to a heading of the page it names."""
    broken, checked = [], 0
    for page in PAGES:
        for target in _links(page):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ...
                continue
            path, _, anchor = unquote(target).partition("#")
            resolved = (page.parent / path).resolve() if path else page
            where = f"{page.relative_to(ROOT).as_posix()}: {target}"
            checked += 1
            if not resolved.is_relative_to(ROOT) or not resolved.is_file():
                broken.append(where)
            elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
                broken.append(f"{where} (no such heading)")
    assert checked > 20
    assert broken == []


def test_the_reference_pages_are_linked():
    """The README links the index of docs/, and the index links every page."""
    assert "docs/README.md" in _links(ROOT / "README.md")
    index = {(ROOT / "docs" / target.partition("#")[0]).resolve() for target in _links(ROOT / "docs" / "README.md")}
    assert DOCS and [page for page in DOCS if page.name != "README.md" and page not in index] == []
