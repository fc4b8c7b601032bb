"""Scenario XML: the bundled tasks load; every kind of bad input is one line and exit 2."""


import pytest

from cgrl_sumo.config import EgoConfig, TrafficConfig
from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario


@pytest.mark.parametrize("task,destination", [("left", "w_out"), ("straight", "n_out"), ("right", "e_out")])
def test_bundled_tasks(task, destination):
    s = load_scenario(task)
    assert s.task == task and s.ego.origin == "s_in" and s.ego.destination == destination
    assert s.net_file.is_file()
    # Table I, at most 15 HVs, the calibrated demand, none ahead of the ego on its own arm
    assert s.traffic == TrafficConfig(arm_rates=("s_in=0",))
    assert (s.traffic.demand, s.traffic.main_rate, s.traffic.minor_rate) == ("flow", 0.1, 0.05)
    assert (s.env.step_length, s.env.decision_interval, s.env.duration) == (0.1, 1.0, 13.0)
    assert s.env.substeps == 10 and s.env.max_decisions == 13


def test_overrides_validate_and_keep_other_fields():
    s = load_scenario("left").with_overrides(hv_count=0, reward__collision_reward=-5)
    assert s.traffic.hv_count == 0 and s.traffic.accel == 6.0 and s.reward.collision_reward == -5
    with pytest.raises(InputError, match="duration"):
        load_scenario("left").with_overrides(duration=0)
    with pytest.raises(InputError, match="no_such_field"):
        load_scenario("left").with_overrides(no_such_field=1)
    with pytest.raises(InputError, match="ambiguous"):
        load_scenario("left").with_overrides(length=4)


def _copy_left(tmp_path, text_edit):
    text = (SCENARIO_DIR / "left.xml").read_text()
    text = text.replace("../networks/", str(SCENARIO_DIR.parent / "networks") + "/")
    path = tmp_path / "mine.xml"
    path.write_text(text_edit(text))
    return path


BAD = [
    ("malformed", lambda t: t.replace("</scenario>", ""), ["malformed XML"]),
    ("unknown element", lambda t: t.replace("<graph ", "<grpah "), ["<grpah>", "unknown element"]),
    ("unknown attribute", lambda t: t.replace('hv_count="15"', 'hv_count="15" colour="red"'), ["<traffic>", "colour"]),
    ("missing net", lambda t: t.replace("intersection.net.xml", "nowhere.net.xml"), ["<net>", "file", "nowhere.net.xml"]),
    ("ego edge", lambda t: t.replace('destination="w_out"', 'destination="x_out"'), ["<ego>", "destination", "x_out"]),
    ("duration", lambda t: t.replace('duration="13.0"', 'duration="0"'), ["<env>", "duration", "> 0"]),
    ("negative duration", lambda t: t.replace('duration="13.0"', 'duration="-3"'), ["<env>", "duration"]),
    ("not a number", lambda t: t.replace('tau="1.5"', 'tau="fast"'), ["<traffic>", "tau", "fast"]),
    ("too many HVs kept", lambda t: t.replace('hv_count="15" demand="flow"', 'hv_count="500" demand="keep"'),
     ["<traffic>", "hv_count", "do not fit"]),
    ("negative demand", lambda t: t.replace('main_rate="0.1"', 'main_rate="-0.1"'), ["<traffic>", "main_rate", ">= 0"]),
    ("negative cap", lambda t: t.replace('hv_count="15"', 'hv_count="-1"'), ["<traffic>", "hv_count", ">= 0"]),
    ("unknown demand", lambda t: t.replace('demand="flow"', 'demand="rush"'), ["<traffic>", "demand", "rush"]),
    ("rate for a missing arm", lambda t: t.replace('arm_rates="s_in=0"', 'arm_rates="x_in=0.2"'), ["<traffic>", "arm_rates", "x_in"]),
    ("malformed arm rate", lambda t: t.replace('arm_rates="s_in=0"', 'arm_rates="s_in"'), ["<traffic>", "arm_rates", "edge=rate"]),
    ("U-turn", lambda t: t.replace('destination="w_out"', 'destination="s_out"'), ["<ego>", "destination"]),
]


@pytest.mark.parametrize("name,edit,words", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_give_one_line_and_exit_2(tmp_path, cli, name, edit, words):
    path = _copy_left(tmp_path, edit)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    message = str(error.value)
    assert str(path) in message and "\n" not in message
    for word in words:
        assert word in message
    done = cli("simulate", "--scenario", str(path), "--episodes", "1")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert str(path) in done.stderr and words[0] in done.stderr


def test_unknown_task_and_backend_exit_2(cli):
    done = cli("simulate", "--scenario", "lefty", "--episodes", "1")
    assert done.returncode == 2 and "lefty" in done.stderr and "Traceback" not in done.stderr
    done = cli("simulate", "--backend", "carla", "--episodes", "1")
    assert done.returncode == 2 and "carla" in done.stderr and "Traceback" not in done.stderr


def test_ego_config_rejects_bad_ladder():
    with pytest.raises(InputError, match="target_speeds"):
        EgoConfig(target_speeds=(9.0, 4.5))
