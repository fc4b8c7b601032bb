"""Every command in the README and docs/ runs as written: each `cgrl-sumo` line is parsed by
the real CLI (a flag or value it would refuse fails here), the cheap ones are run for real,
each study script's `--help` runs, and the README's Python API example runs. Links to files
in the repository point at files that exist."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from cgrl_sumo.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))
# Cheap enough to run on every test run, and writing nothing into the repository.
# cheap: a table of committed rows (not --rank's bootstrap, a minute), a short simulation, a --help
CHEAP = re.compile(r"^cgrl-sumo (table docs/(?!.*--rank)|(simulate|compare) .*--episodes (\d|1\d)\b|[a-z-]+ --help$)")


def commands(page: Path) -> list[str]:
    """The shell commands of a page's code: indented or fenced lines that start with
    cgrl-sumo, python docs/studies/ or docs/studies/, continuation lines joined, comments cut."""
    found, text = [], page.read_text()
    lines = text.splitlines()
    in_fence, k = False, 0
    while k < len(lines):
        line = lines[k]
        if line.strip().startswith("```"):
            in_fence = not in_fence
        code = in_fence or line.startswith("    ")
        stripped = line.strip()
        if code and re.match(r"(cgrl-sumo|python docs/studies/|docs/studies/)", stripped):
            while stripped.endswith("\\") and k + 1 < len(lines):
                k += 1
                stripped = stripped[:-1] + " " + lines[k].strip()
            found.append(stripped)
        k += 1
    return found


def _without_comment(command: str) -> list[str]:
    return shlex.split(command, comments=True)


ALL = [(page.relative_to(ROOT), command) for page in PAGES for command in commands(page)]


def test_the_pages_hold_commands():
    assert len([c for _, c in ALL if c.startswith("cgrl-sumo")]) >= 20  # the extraction finds them


@pytest.mark.unit
@pytest.mark.parametrize("page, command", [pc for pc in ALL if pc[1].startswith("cgrl-sumo")], ids=lambda v: str(v)[:80])
def test_every_cli_command_parses(page, command):
    argv = _without_comment(command)[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as error:
        assert error.code == 0, f"{page}: `{command}` is refused by the CLI"


@pytest.mark.parametrize("page, command", [pc for pc in ALL if CHEAP.match(pc[1])], ids=lambda v: str(v)[:80])
def test_cheap_commands_run(page, command):
    done = subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", *_without_comment(command)[1:]], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{page}: `{command}`:\n{done.stderr}"


@pytest.mark.parametrize("script", sorted({_without_comment(c)[1] for _, c in ALL if c.startswith("python docs/studies/")}))
def test_study_scripts_answer_help(script):
    assert (ROOT / script).is_file(), script
    done = subprocess.run([sys.executable, script, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "usage" in done.stdout, done.stderr


@pytest.mark.unit
def test_shell_studies_named_in_the_pages_exist():
    for _, command in ALL:
        if command.startswith("docs/studies/"):
            assert (ROOT / _without_comment(command)[0]).is_file(), command


@pytest.mark.unit
@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_at_files(page):
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
        if "://" in target:
            continue
        assert (page.parent / target).exists(), f"{page.relative_to(ROOT)} links to {target}, which does not exist"


def test_the_python_api_example_runs():
    readme = (ROOT / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "make_env" in b and ".learn(" not in b]
    assert blocks, "the README shows the Python API"
    done = subprocess.run([sys.executable, "-c", blocks[0]], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr


PUBLISHED = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", PUBLISHED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_published_table_is_what_its_command_prints_today(page, monkeypatch):
    """A table between <!-- table: COMMAND --> and <!-- end table --> equals what COMMAND
    prints from the committed CSVs now (``cgrl-sumo table --docs PAGE`` reprints it)."""
    from cgrl_sumo.cli.sweep import doc_table_output
    from cgrl_sumo.experiments.tables import doc_tables

    monkeypatch.chdir(ROOT)
    for command, published in doc_tables(page.read_text()):
        assert published == doc_table_output(command), f"{page.name}: {command}: reprint with cgrl-sumo table --docs {page.name}"


@pytest.mark.parametrize("page", [ROOT / "README.md", ROOT / "docs" / "results.md"], ids=lambda p: p.name)
def test_the_results_pages_copy_no_table_by_hand(page):
    """Every table row of the README and the results page lies inside a marked block."""
    from cgrl_sumo.experiments.tables import doc_tables

    text = page.read_text()
    marked = "".join(block for _, block in doc_tables(text))
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert rows and doc_tables(text)
    assert all(row in marked for row in rows), [row for row in rows if row not in marked][:3]


def test_a_changed_table_is_caught_and_reprinted(tmp_path):
    from cgrl_sumo.cli import main

    page = tmp_path / "page.md"
    command = f"cgrl-sumo table --table3 --brief {ROOT / 'docs/data/table3-sumo.csv'}"
    page.write_text(f"intro\n\n<!-- table: {command} -->\n| model | stale |\n<!-- end table -->\n\nafter\n")
    assert main(["table", "--docs", str(page)]) == 0
    text = page.read_text()
    assert "| stale |" not in text and "| cgrl | " in text and text.endswith("<!-- end table -->\n\nafter\n")
