"""The frontier command: the rule grid on held-out episodes (cached, resumed), the front's
maths, and the learners of a sweep beside them."""

import csv
import math

import pytest

from cgrl_sumo.experiments.frontier import Point, front_at, frontier_table, published_rule_points, rule_front
from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario


def _p(cr, av):
    return Point("gap", f"{cr}/{av}", cr, av, 80.0)


@pytest.mark.unit
def test_front_keeps_the_non_dominated_points_and_interpolates():
    points = [_p(4, 6.0), _p(10, 7.0), _p(12, 6.5), _p(20, 9.0), _p(25, 8.0)]
    front = rule_front(points)
    assert [(p.collision_pct, p.avg_speed) for p in front] == [(4, 6.0), (10, 7.0), (20, 9.0)]
    assert front_at(front, 8.0) == pytest.approx(15.0) and front_at(front, 6.5) == pytest.approx(7.0)
    assert math.isnan(front_at(front, 9.5)) and math.isnan(front_at(front, 5.0))


@pytest.mark.unit
def test_a_published_table_gives_back_its_rule_points_and_front(tmp_path):
    """published_rule_points reads the gap rows frontier_table wrote, to its two decimals,
    and none of its references or learners."""
    rules = [Point("gap", "gap 3 m / 4 s", 13.254, 8.3021, 85.4, 1.49, 0.0, 1, 2000),
             Point("gap", "gap 4.5 m / 4 s", 8.55, 6.7049, 71.2, 1.23, 0.0, 1, 2000),
             Point("gap", "gap 2 m / 6 s", 18.45, 8.56, 81.4, 1.7, 0.0, 1, 2000)]
    others = [Point("reference", "constant", 22.85, 9.0, 77.1, 1.84, 0.0, 1, 2000),
              Point("learner", "cgrl", 9.8, 7.5, 77.8, 1.03, 0.1, 3, 2000)]
    table = tmp_path / "frontier-left.md"
    table.write_text(frontier_table("left", rules, others[:1], others[1:]))
    read = published_rule_points(table)
    assert sorted((p.label, p.collision_pct, p.avg_speed, p.arrival_pct, p.eval_episodes) for p in read) == sorted(
        (p.label, round(p.collision_pct, 2), round(p.avg_speed, 2), p.arrival_pct, 2000) for p in rules)
    assert front_at(rule_front(read), 7.5) == pytest.approx(front_at(rule_front(rules), 7.5), abs=0.02)


@pytest.mark.slow
def test_frontier_command_runs_the_grid_once_and_places_the_sweep(tmp_path, cli):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    columns = ["kind", "model", "task", "seed", "backend", "collision_pct", "arrival_pct", "avg_reward", "avg_speed",
               "crossing_time", "train_episodes", "eval_episodes", "wall_time"]
    with (sweep / "results.csv").open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for seed, (cr, av) in enumerate(((10.0, 7.0), (14.0, 7.4))):  # two seeds of one learner
            writer.writerow(["model", "gcn-gat-d3qn", "left", seed, "sumo", cr, 70.0, 6.0, av, 5.0, 1000, 2000, 100.0])
        writer.writerow(["model", "cgrl", "left", 0, "highway", 30.0, 60.0, 5.0, 6.0, 5.0, 1000, 2000, 100.0])  # not SUMO's
    args = ["frontier", f"mine={sweep}", "--tasks", "left", "--episodes", "6", "--distances", "3", "6", "--horizons", "4",
            "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "figures"), "--workers", "2"]
    done = cli(*args)
    assert done.returncode == 0, done.stderr
    assert "4 to run on 2 process(es)" in done.stderr
    assert (tmp_path / "figures" / "frontier-left.png").stat().st_size > 10_000
    table = (tmp_path / "figures" / "frontier-left.md").read_text()
    assert "| mine: gcn-gat-d3qn | learner | 2 | 2000 | 12.00 | 2.00 | 7.20 |" in table  # mean and half range over seeds
    assert "gap 3 m / 4 s" in table and "| constant | reference |" in table and "| sumo | reference |" in table
    assert "cgrl" not in table  # evaluated on highway-env: not a point of SUMO's front
    assert len(list((tmp_path / "cache").glob("*.json"))) == 4
    again = cli(*args)
    assert again.returncode == 0 and "to run" not in again.stderr  # every point cached: nothing simulated again
    route = cli(*args[:-2], "--route-rule", "--out", str(tmp_path / "route-figures"))  # the route-predicting rule beside it
    assert route.returncode == 0, route.stderr
    assert "4 of 6 points cached, 2 to run" in route.stderr
    table = (tmp_path / "route-figures" / "frontier-left.md").read_text()
    assert "| gap-route 3 m / 4 s | gap-route |" in table and "| gap 3 m / 4 s | gap |" in table and "route front C.R. |" in table
    assert {p.label for p in published_rule_points(tmp_path / "route-figures" / "frontier-left.md", "gap-route")} == {
        "gap-route 3 m / 4 s", "gap-route 6 m / 4 s"}
    assert {p.kind for p in published_rule_points(tmp_path / "route-figures" / "frontier-left.md")} == {"gap"}
    edited = tmp_path / "edited.xml"  # left, one field changed: its cached points are not this scenario's
    net = load_scenario("left").net_file
    edited.write_text(SCENARIO_DIR.joinpath("left.xml").read_text().replace('file="../networks/intersection.net.xml"', f'file="{net}"')
                      .replace('duration="13.0"', 'duration="12.0"'))
    changed = cli("frontier", f"mine={sweep}", "--tasks", str(edited), "--episodes", "6", "--distances", "3", "--horizons", "4",
                  "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "edited-figures"))
    assert changed.returncode == 0, changed.stderr
    assert "0 of 3 points cached, 3 to run" in changed.stderr and "3 of them cached for another version" in changed.stderr
    highway = cli("frontier", f"mine={sweep}", "--backend", "highway", "--tasks", "left", "--episodes", "4", "--distances", "3",
                  "--horizons", "4", "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "figures"))
    assert highway.returncode == 0, highway.stderr
    assert "no learner evaluated on highway" not in highway.stderr
    table = (tmp_path / "figures" / "frontier-highway-left.md").read_text()  # beside SUMO's, not over it
    assert table.startswith("# Frontier on left (highway)") and "| mine: cgrl | learner | 1 | 2000 | 30.00 |" in table
    assert "| sumo | reference |" not in table and "gap 3 m / 4 s" in table and "| gcn-gat-d3qn | learner" not in table
    assert "| paper: cgrl (its traffic) | paper |  | 2000 | 13.50 |  | 7.81 |  |" in table  # the paper's Table III, no spread given
    assert (tmp_path / "figures" / "frontier-left.md").read_text().startswith("# Frontier on left (sumo)")
    (sweep / "results.csv").write_text("\n".join(line for line in (sweep / "results.csv").read_text().splitlines() if "highway" not in line))
    again = cli("frontier", str(sweep), "--backend", "highway", "--tasks", "left", "--episodes", "4", "--distances", "3",
                "--horizons", "4", "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "figures"))
    assert again.returncode == 0 and f"{sweep}: no learner evaluated on highway (its rows: sumo)" in again.stderr, again.stderr
    missing = cli("frontier", str(tmp_path / "nowhere"), "--tasks", "left", "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "x"))
    assert missing.returncode == 2 and "results.csv" in missing.stderr and "Traceback" not in missing.stderr
    assert not (tmp_path / "x").exists()
