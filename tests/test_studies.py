"""Every study in docs/studies/ runs as its page says: the Python scripts for real at a tiny
budget, the shell scripts with each of their cgrl-sumo commands parsed by the real CLI (their
full runs take hours; the commands they would run are checked to be valid)."""

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "docs" / "studies"


def run_script(*args: str, timeout: float = 600, env: dict | None = None) -> subprocess.CompletedProcess:
    done = subprocess.run([*args], capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)
    assert done.returncode == 0, f"{' '.join(args)} failed:\n{done.stdout}\n{done.stderr}"
    return done


def parse_only_cli(tmp_path: Path) -> tuple[Path, Path]:
    """An executable that parses its arguments with cgrl-sumo's own parser (exit 2 on a bad
    one, as the CLI would) and logs them, in place of running them."""
    log = tmp_path / "commands.log"
    shim = tmp_path / "cgrl-sumo-parse-only"
    shim.write_text(f"#!{sys.executable}\nimport sys\nfrom cgrl_sumo.cli import build_parser\n"
                    "build_parser().parse_args(sys.argv[1:])\n"
                    f"open({str(log)!r}, 'a').write(' '.join(sys.argv[1:]) + '\\n')\n")
    shim.chmod(shim.stat().st_mode | stat.S_IEXEC)
    return shim, log


def test_every_study_has_a_page_and_its_scripts_are_listed_on_it():
    for folder in sorted(p for p in STUDIES.iterdir() if p.is_dir()):
        page = (folder / "README.md").read_text()
        for script in sorted(folder.glob("*.py")) + sorted(folder.glob("*.sh")):
            assert script.name in page, f"{folder.name}/README.md does not say how to run {script.name}"


@pytest.mark.parametrize("script", sorted(STUDIES.glob("*/*.sh")), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shell_studies_run_only_valid_commands(script, tmp_path):
    shim, log = parse_only_cli(tmp_path)
    env = os.environ | {"CGRL_SUMO": str(shim), "EPISODES": "2", "EVAL_EPISODES": "2", "SEEDS": "0", "HELDOUT": "2"}
    run_script("bash", str(script), str(tmp_path / "out"), env=env)
    commands = log.read_text().splitlines()
    assert commands, f"{script.name} ran no cgrl-sumo command"


def test_the_constructed_mask_study_runs():
    done = run_script(sys.executable, str(STUDIES / "mask-collapse" / "constructed.py"), "--seeds", "0", "--steps", "3")
    assert "| gate | without information terms (lambda_info 0) |" in done.stdout


def test_the_conflict_graph_study_runs():
    done = run_script(sys.executable, str(STUDIES / "neighbours" / "conflict_graph.py"), "--episodes", "1", "--tasks", "right")
    assert done.stdout.count("| right |") == 3  # paper, radius, conflict


def test_the_hindsight_study_runs(cli):
    """Its row for the 2-decision foresight, on the held-out episodes, with `constant` replayed
    on them as the package's own simulate plays it."""
    import json

    done = run_script(sys.executable, str(STUDIES / "hindsight" / "hindsight.py"), "--tasks", "right", "--episodes", "3",
                      "--horizon", "2")
    row = next(line for line in done.stdout.splitlines() if line.startswith("| right | 2 decisions | 3 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    constant = cli("simulate", "--scenario", "right", "--policy", "constant", "--episodes", "3", "--heldout", "--json", check=True)
    summary = json.loads(constant.stdout)
    assert float(cells[3]) == pytest.approx(summary["collision_pct"]) and float(cells[4]) == pytest.approx(summary["avg_speed"], abs=0.01)
    assert 0.0 <= float(cells[5]) <= 100.0 and 0.0 <= float(cells[9]) <= 100.0


def test_the_learners_line_study_reads_the_committed_rows():
    done = run_script(sys.executable, str(STUDIES / "learners-frontier" / "line.py"), "docs/data/table3-sumo.csv",
                      "docs/data/levers-1000-sumo.csv", "--models", "cgrl", "--tasks", "left", "--at", "8.0", "--front", "docs/figures")
    row = next(line for line in done.stdout.splitlines() if line.startswith("| cgrl | left |"))
    assert float(row.split("|")[6].split("+-")[0]) > 8.0  # the line at 8 m/s passes above the goal's 8 %


def test_the_speed_study_runs_on_a_run(tmp_path, cli):
    cli("train", "--model", "gcn-dqn", "--scenario", "right", "--episodes", "2", "--out", str(tmp_path), "--no-progress", check=True)
    run = next(tmp_path.iterdir())
    done = run_script(sys.executable, str(STUDIES / "learners-frontier" / "speed_given_up.py"), str(run), "--episodes", "3")
    assert run.name in done.stdout


@pytest.mark.slow
def test_the_rllib_study_runs_both_learners_and_reads_its_committed_rows(tmp_path):
    pytest.importorskip("ray.rllib")
    script = str(STUDIES / "rllib" / "compare.py")
    rows = tmp_path / "rows.csv"
    done = run_script(sys.executable, script, str(tmp_path / "runs"), "--seeds", "0", "--episodes", "12", "--eval-episodes", "3",
                      "--runners", "0", "--csv", str(rows))
    assert "| cgrl-sumo | - | 1 | 12 |" in done.stdout and "| RLlib DQN | 0 | 1 |" in done.stdout, done.stdout
    assert rows.read_text().splitlines()[0].startswith("kind,model,task,seed,backend,collision_pct")
    published = run_script(sys.executable, script, "--results-from", str(ROOT / "docs" / "data" / "rllib-dqn-left.csv"))
    assert "| RLlib DQN | 0 | 3 |" in published.stdout


def test_the_real_junctions_study_writes_and_runs_drawn_junctions(tmp_path):
    pytest.importorskip("sumo")
    script = str(STUDIES / "real-junctions" / "sample.py")
    rows = tmp_path / "rows.csv"
    done = run_script(sys.executable, script, str(tmp_path / "out"), "--junctions", "2", "--episodes", "2", "--workers", "1",
                      "--csv", str(rows))
    assert done.stdout.startswith("seed 0: 2 of ") and "| sumo <= constant |" in done.stdout
    assert "Traceback" not in done.stdout and rows.read_text().startswith("net,junction,type,arms,task")
    published = run_script(sys.executable, script, "--results-from", str(ROOT / "docs" / "data" / "real-junctions-sample.csv"))
    assert published.stdout.count("\n") >= 60


def test_the_gallery_prints_its_published_rows_as_its_page_shows_them():
    script = str(STUDIES / "real-junctions" / "gallery.py")
    published = run_script(sys.executable, script, "--results-from", str(ROOT / "docs" / "data" / "real-junctions-gallery.csv"))
    assert published.returncode == 0, published.stderr
    lines = [line for line in published.stdout.splitlines() if line.startswith("| ")]
    assert len(lines) == 6 and lines[-1].startswith("| A10KW/osm.net.xml | 2840903189 | ")  # four junctions under the header
    page = (STUDIES / "real-junctions" / "README.md").read_text()
    assert all(line in page for line in lines)  # the page's table is the rows'
