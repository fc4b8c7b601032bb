"""cgrl-sumo sweep: the grid, its results table, and Ray for real (a local cluster, a killed
worker, a cluster started with `ray start`)."""

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from cgrl_sumo.experiments.sweep import ResultRow, SweepSpec, table3_markdown

TINY = ["--models", "gcn-dqn", "--tasks", "right", "--seeds", "0", "--no-references", "--no-progress"]


def _row(model, task, seed, cr, ar=6.0, av=8.0, kind="model"):
    """A result row as a cell's JSON held it before the typed row (a reference's policy under
    "model", its seed ""): read through ResultRow.from_json, as collect() reads old sweeps."""
    return ResultRow.from_json({"kind": kind, "model": model, "task": task, "seed": seed, "backend": "sumo", "collision_pct": cr,
                                "arrival_pct": 100 - cr, "avg_reward": ar, "avg_speed": av, "crossing_time": None,
                                "train_episodes": 10, "eval_episodes": 10, "wall_time": 1.0})


def test_a_result_row_reads_both_layouts():
    reference = _row("constant", "left", "", 30.0, kind="reference")
    assert (reference.policy, reference.model, reference.seed, reference.label) == ("constant", "", None, "constant")
    assert ResultRow.from_json(reference.to_json()) == reference
    assert reference.csv_row()["model"] == "constant" and reference.csv_row()["seed"] == ""
    learner = _row("cgrl", "left", 2, 10.0)
    assert (learner.model, learner.policy, learner.seed) == ("cgrl", "", 2)


def test_table3_means_over_seeds_with_t_intervals_and_bold_best():
    rows = [_row("gcn-dqn", "left", s, cr) for s, cr in enumerate((20.0, 22.0, 24.0))]
    rows += [_row("cgrl", "left", s, cr, ar=7.0) for s, cr in enumerate((10.0, 10.0, 13.0))]
    rows += [_row("constant", "left", "", 30.0, kind="reference")]
    text = table3_markdown(rows, SweepSpec(models=("gcn-dqn", "cgrl"), tasks=("left",)))
    ours = text.split("Arrival rate")[0]  # the paper's rows follow under the same names
    lines = {line.split("|")[1].strip(): line for line in ours.splitlines() if line.startswith("| ")}
    # mean 22, sd 2, t(2) = 4.303: half-width 4.303 * 2 / sqrt(3) = 4.97
    assert "| 22.0 +- 5.0 |" in lines["gcn-dqn"] and "**11.0 +- 4.3**" in lines["cgrl"] and "**7.00 +- 0.00**" in lines["cgrl"]
    assert "30.0" in lines["*constant* (reference)"]
    assert "13.50" in text  # the paper's table beside it


def test_bad_grids_are_one_line_and_write_nothing(cli, tmp_path):
    out = tmp_path / "sweep"
    for args, words in (
        (["--models", "gcn-dqn", "gpt"], ["--models", "gpt"]),
        (["--tasks", "uphill"], ["uphill", "scenario"]),
        (["--backend", "carla"], ["--backend", "carla"]),
        (["--address", "127.0.0.1:9"], ["--address", "no Ray head node"]),
        (["--set", "learner.lr=-1"], ["--set", "lr"]),
    ):
        done = cli("sweep", "--out", str(out), *args)
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and all(w in done.stderr for w in words), done.stderr
        assert not out.exists()
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"grid": SweepSpec(seeds=(7,)).to_json()}))
    done = cli("sweep", "--out", str(out))
    assert done.returncode == 2 and "different sweep" in done.stderr and "seeds" in done.stderr
    assert json.loads((out / "sweep.json").read_text())["grid"]["seeds"] == [7]  # untouched


def _results_csv(path, rows):
    from cgrl_sumo.experiments.sweep.results import RESULT_COLUMNS

    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RESULT_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(row.csv_row())


def _result(model, seed, cr, episodes=40, eval_episodes=20, kind="model", task="right"):
    return ResultRow.from_json({"kind": kind, "model": model, "task": task, "seed": seed, "backend": "sumo",
                                "collision_pct": cr, "arrival_pct": 90.0 - cr, "avg_reward": 6.25, "avg_speed": 8.5,
                                "crossing_time": None if kind == "reference" else 5.5, "train_episodes": episodes,
                                "eval_episodes": eval_episodes, "wall_time": 12.5})


@pytest.mark.unit
def test_results_from_another_machine_count_as_finished(tmp_path):
    """A results.csv written elsewhere: its rows of this grid's cells are read back exactly,
    the others left out; once imported, the driver counts the cells finished and the table
    holds them; a row whose budget differs from the grid's is one line naming it."""
    from dataclasses import replace

    from cgrl_sumo.errors import InputError
    from cgrl_sumo.experiments.sweep import cells_of, collect
    from cgrl_sumo.experiments.sweep.cell import finished_row
    from cgrl_sumo.experiments.sweep.results import read_results_csv, write_imported

    spec = SweepSpec(models=("gcn-dqn",), tasks=("right",), seeds=(0, 1), episodes=40, eval_episodes=20)
    cells = cells_of(spec)
    theirs = [_result("gcn-dqn", 0, 3.5), _result("cgrl", 0, 1.0), _result("gcn-dqn", 7, 2.0),
              _result("constant", None, 4.85, episodes=0, kind="reference"), _result("gcn-dqn", 1, 9.0, task="left")]
    source = tmp_path / "results.csv"
    _results_csv(source, theirs)
    found = read_results_csv(source, spec, cells)
    assert {c.name: r for c, r in found.items()} == {"right__gcn-dqn__s0": theirs[0], "right__constant": theirs[3]}
    out = tmp_path / "sweep"
    assert all(finished_row(c, spec, out) is None for c in cells)
    write_imported(out, found)
    assert finished_row(cells[0], spec, out) == theirs[0] and finished_row(cells[1], spec, out) is None
    assert sorted(collect(out), key=lambda r: r.label) == sorted(found.values(), key=lambda r: r.label)
    write_imported(out, {cells[0]: replace(theirs[0], collision_pct=50.0)})  # an imported row is never overwritten
    assert finished_row(cells[0], spec, out) == theirs[0]

    for row, words in ((_result("gcn-dqn", 1, 3.5, eval_episodes=2000), ["line 3", "eval_episodes", "2000", "20"]),
                       (_result("gcn-dqn", 1, 3.5, episodes=1000), ["line 3", "train_episodes", "1000"]),
                       (replace(_result("gcn-dqn", 1, 3.5), backend="highway"), ["line 3", "backend", "highway"]),
                       (theirs[0], ["line 3", "second row", "right__gcn-dqn__s0"])):
        _results_csv(source, [theirs[0], row])
        with pytest.raises(InputError) as error:
            read_results_csv(source, spec, cells)
        assert str(source) in str(error.value) and all(w in str(error.value) for w in words), error.value
    source.write_text("kind,model,task\nmodel,gcn-dqn,right\n")
    with pytest.raises(InputError, match="column 'seed': missing"):
        read_results_csv(source, spec, cells)


def _scenario_file(path, task):
    """The bundled left task as the user's own file at ``path``, named ``task`` (or by its file name if None)."""
    from cgrl_sumo.sim.scenario import NETWORK_DIR, SCENARIO_DIR

    text = (SCENARIO_DIR / "left.xml").read_text()
    text = text.replace("../networks/intersection.net.xml", str(NETWORK_DIR / "intersection.net.xml"))
    text = text.replace('<scenario task="left">', f'<scenario task="{task}">' if task else "<scenario>")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


@pytest.mark.unit
def test_a_grid_of_scenario_files_goes_by_their_task_names(tmp_path):
    """Scenario paths in --tasks: cells, rows and imports go by each scenario's task name,
    never its path (an absolute path in a cell's file name wrote outside the sweep folder);
    two files of one name in a grid, a CSV with no row of the grid and an unusable name are
    refused with one line."""
    from cgrl_sumo.errors import InputError
    from cgrl_sumo.experiments.sweep import cells_of
    from cgrl_sumo.experiments.sweep.results import read_results_csv
    from cgrl_sumo.sim.scenario import load_scenario

    dense, plain = _scenario_file(tmp_path / "a" / "dense.xml", "dense-left"), _scenario_file(tmp_path / "plain.xml", None)
    spec = SweepSpec(models=("gcn-dqn",), tasks=(dense, plain), seeds=(0,), episodes=40, eval_episodes=20)
    cells = cells_of(spec)
    assert [c.name for c in cells] == ["dense-left__gcn-dqn__s0", "plain__gcn-dqn__s0", "dense-left__constant",
                                       "dense-left__gap", "dense-left__sumo", "plain__constant", "plain__gap", "plain__sumo"]
    source = tmp_path / "results.csv"
    theirs = [_result("gcn-dqn", 0, 3.5, task="dense-left"), _result("gcn-dqn", 0, 7.0, task="left")]
    _results_csv(source, theirs)
    assert {c.name: r for c, r in read_results_csv(source, spec, cells).items()} == {"dense-left__gcn-dqn__s0": theirs[0]}

    _results_csv(source, theirs[1:])  # rows, none of them this grid's: the wrong file, most likely
    with pytest.raises(InputError) as error:
        read_results_csv(source, spec, cells)
    assert all(w in str(error.value) for w in (str(source), "none of its 1 rows", "its tasks: left", "dense-left, plain"))
    _results_csv(source, [])  # a header only (a sweep stopped before any cell finished): nothing to import
    assert read_results_csv(source, spec, cells) == {}

    twin = _scenario_file(tmp_path / "b" / "dense.xml", "dense-left")
    with pytest.raises(InputError, match="both task 'dense-left'"):
        SweepSpec(tasks=(dense, twin))
    for bad in ("a/b", "..", " "):
        with pytest.raises(InputError, match="<scenario> task: .*not a usable name"):
            load_scenario(_scenario_file(tmp_path / f"bad{len(bad)}{bad == '..'}.xml", bad))


def test_bad_results_from_is_one_line_and_writes_nothing(cli, tmp_path):
    out, source = tmp_path / "sweep", tmp_path / "results.csv"
    _results_csv(source, [ResultRow.from_json({**_result("gcn-dqn", 0, 3.5).to_json(), "avg_speed": "fast"})])
    for path, words in ((source, ["line 2", "avg_speed", "'fast'", "not a number"]), (tmp_path / "none.csv", ["none.csv", "cannot be read"])):
        done = cli("sweep", "--out", str(out), *TINY, "--episodes", "40", "--eval-episodes", "20", "--results-from", str(path))
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and all(w in done.stderr for w in words), done.stderr
        assert not out.exists()


@pytest.mark.slow
def test_a_sweep_runs_only_the_cells_another_machine_did_not_finish(cli, tmp_path):
    out, source = tmp_path / "sweep", tmp_path / "results.csv"
    _results_csv(source, [_result("gcn-dqn", 0, 3.5, episodes=10, eval_episodes=5)])
    grid = ["--models", "gcn-dqn", "--tasks", "right", "--seeds", "0", "1", "--no-references", "--episodes", "10",
            "--eval-episodes", "5", "--workers", "1", "--out", str(out)]
    done = cli("sweep", *grid, "--results-from", str(source))
    assert done.returncode == 0, done.stderr
    assert "1 cell imported" in done.stderr
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["sumo__right__gcn-dqn__s1"]  # seed 0 was not rerun
    rows = {r["seed"]: r for r in csv.DictReader(open(out / "results.csv"))}
    assert rows["0"]["collision_pct"] == "3.5" and rows["1"]["train_episodes"] == "10"
    assert "2 of 2 learner cells finished (1 of them imported" in (out / "table3.md").read_text()
    again = cli("sweep", *grid)  # without the CSV: the imported cell stays finished
    assert again.returncode == 0 and "2 of 2 cells finished before, 0 to run" in again.stderr, again.stderr


def _csv_episodes(run_dir):
    return [int(r["episode"]) for r in csv.DictReader(open(run_dir / "episodes.csv"))]


@pytest.mark.slow
def test_a_killed_worker_resumes_and_matches_an_uninterrupted_run(tmp_path):
    grid = TINY + ["--episodes", "40", "--eval-episodes", "20", "--checkpoint-every", "5", "--workers", "1"]
    killed_out, clean_out = tmp_path / "killed", tmp_path / "clean"
    run_dir = killed_out / "runs" / "sumo__right__gcn-dqn__s0"
    sweep = subprocess.Popen([sys.executable, "-m", "cgrl_sumo.cli", "sweep", "--out", str(killed_out), *grid],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline:  # kill the worker mid-training, after a checkpoint or two
        if (run_dir / "worker.pid").is_file() and (run_dir / "episodes.csv").is_file() and len(_csv_episodes(run_dir)) >= 12:
            break
        time.sleep(0.2)
    first_pid = int((run_dir / "worker.pid").read_text())
    os.kill(first_pid, signal.SIGKILL)
    stdout, stderr = sweep.communicate(timeout=600)
    assert sweep.returncode == 0, stderr
    assert int((run_dir / "worker.pid").read_text()) != first_pid  # Ray retried the cell in a new worker
    assert _csv_episodes(run_dir) == list(range(40))  # every episode exactly once

    done = subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", "sweep", "--out", str(clean_out), *grid],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    killed = json.loads((run_dir / "result.json").read_text())
    clean = json.loads((clean_out / "runs" / run_dir.name / "result.json").read_text())
    for key in ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "crossing_time"):
        assert killed[key] == clean[key], key
    # the same command again is idempotent: nothing reruns, the table is rewritten
    again = subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", "sweep", "--out", str(clean_out), *grid],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "| gcn-dqn |" in again.stdout
    assert json.loads((clean_out / "runs" / run_dir.name / "result.json").read_text()) == clean


_ONE_WORKER = """
import json, sys
from cgrl_sumo.experiments.sweep.cell import run_cell
from cgrl_sumo.experiments.sweep.spec import SweepSpec, cells_of
spec = SweepSpec(models=("cgrl", "gcn-dqn"), tasks=("right",), seeds=(0,), episodes=8, eval_episodes=5, references=False)
print(json.dumps([run_cell(cell, spec, sys.argv[1]).to_json() for cell in cells_of(spec)]))
"""


@pytest.mark.slow
def test_cells_run_one_after_another_in_a_worker_give_a_fresh_workers_results(cli, tmp_path):
    """Sweep workers are reused from cell to cell: the second cell of a worker (after another
    model's training and evaluation, libsumo closed and restarted) gives the row a sweep of
    that cell alone gives, where it evaluates on two processes (the cluster's other CPU idle)."""
    shared = subprocess.run([sys.executable, "-c", _ONE_WORKER, str(tmp_path / "shared")], capture_output=True, text=True,
                            timeout=600)
    assert shared.returncode == 0, shared.stderr
    second = json.loads(shared.stdout.splitlines()[-1])[1]
    assert second["model"] == "gcn-dqn"
    alone = cli("sweep", "--models", "gcn-dqn", "--tasks", "right", "--seeds", "0", "--no-references", "--episodes", "8",
                "--eval-episodes", "5", "--workers", "2", "--no-progress", "--out", str(tmp_path / "alone"))
    assert alone.returncode == 0, alone.stderr
    fresh = json.loads((tmp_path / "alone" / "runs" / "sumo__right__gcn-dqn__s0" / "result.json").read_text())
    (report,) = (tmp_path / "alone" / "runs" / "sumo__right__gcn-dqn__s0" / "evaluation").glob("*.json")
    assert json.loads(report.read_text())["workers"] == 2  # the idle CPU evaluated too
    for key in ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "crossing_time"):
        assert second[key] == fresh[key], key


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_sweep_joins_a_cluster_started_with_ray_start(tmp_path):
    port = _free_port()
    temp_dir = f"/tmp/rt{os.getpid()}"  # unix socket paths must stay short
    ray_bin = os.path.join(os.path.dirname(sys.executable), "ray")
    # Ray >= 2.59 authenticates with a token: the head and the driver share it
    env = os.environ | {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": os.urandom(16).hex()}
    head = subprocess.Popen([ray_bin, "start", "--head", "--port", str(port), "--num-cpus", "1", "--block",
                             "--include-dashboard=false", "--node-ip-address", "127.0.0.1", "--temp-dir", temp_dir,
                             "--disable-usage-stats"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=os.setsid, env=env)  # its own process group, stopped as one
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        out = tmp_path / "sweep"
        done = subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", "sweep", "--out", str(out), *TINY,
                               "--episodes", "3", "--eval-episodes", "3", "--address", f"127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=600, env=env)
        assert done.returncode == 0, done.stderr
        rows = list(csv.DictReader(open(out / "results.csv")))
        assert [(r["model"], r["task"], r["seed"]) for r in rows] == [("gcn-dqn", "right", "0")]
        assert json.loads((out / "sweep.json").read_text())["runs"][0]["cpus"] == 1  # the cluster's, not ours
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # --block: ray start stops the processes it started
        head.wait(timeout=60)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_on_the_driver_leaves_the_cells_resumable(tmp_path, signum, interruptible):
    out = tmp_path / "sweep"
    # long enough that the cell cannot finish between the signal and the driver acting on it
    # (40 episodes of the tiny task did, once the learner got fast: the table then read 1 of 1)
    command = [sys.executable, "-m", "cgrl_sumo.cli", "sweep", "--out", str(out), *TINY, "--episodes", "200",
               "--eval-episodes", "5", "--checkpoint-every", "5", "--workers", "1"]
    log = out / "runs" / "sumo__right__gcn-dqn__s0" / "episodes.csv"
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.time() + 300
    while time.time() < deadline and not (log.is_file() and len(_csv_episodes(log.parent)) >= 12):
        time.sleep(0.2)
    driver.send_signal(signum)
    _, stderr = driver.communicate(timeout=120)
    assert driver.returncode == 130 and "Traceback" not in stderr and "resumes from its checkpoint" in stderr
    assert "0 of 1 learner cells finished" in (out / "table3.md").read_text()  # the tables of what finished
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert _csv_episodes(log.parent) == list(range(200))
