"""Config dataclasses: value parsing, nested partial overrides, validation naming the field."""

import pytest

from cgrl_sumo.config import EnvConfig, LearnerConfig, ModelConfig, TrafficConfig, TrainConfig, build, override, to_dict
from cgrl_sumo.errors import ConfigError
from cgrl_sumo.learn.runs import make_train_config, model_name, run_name
from cgrl_sumo.sim.scenario import load_scenario

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess


@pytest.mark.parametrize("text,value", [("true", True), ("False", False), ("1", True), ("0", False)])
def test_bools_parse_from_text(text, value):
    assert build(ModelConfig, {"dueling": text}).dueling is value


def test_bad_bool_int_and_tuple_name_the_field():
    with pytest.raises(ConfigError, match="dueling: must be true or false"):
        build(ModelConfig, {"dueling": "yes please"})
    with pytest.raises(ConfigError, match="hidden: cannot read '6.5' as int"):
        build(ModelConfig, {"hidden": "6.5"})
    with pytest.raises(ConfigError, match="x_range: needs 2 values, got 3"):
        build(EnvConfig, {"x_range": "-1 0 1"})
    with pytest.raises(ConfigError, match="no_such: unknown field"):
        build(ModelConfig, {"no_such": 1})


def test_tuples_parse_from_space_separated_text_and_lists():
    assert build(EnvConfig, {"x_range": "-50 50"}).x_range == (-50.0, 50.0)
    assert build(TrafficConfig, {"arm_rates": "w_in=0.2 e_in=0.3"}).rate_overrides == {"w_in": 0.2, "e_in": 0.3}
    assert build(EnvConfig, {"y_range": [-10, 10]}).y_range == (-10.0, 10.0)
    assert int(build(LearnerConfig, {"batch_size": 32.0}).batch_size) == 32  # a whole float is an int


def test_nested_partial_overrides_keep_every_other_default():
    config = override(TrainConfig(), {"learner.lr": "3e-4", "model.heads": 2, "causal.beta": 0.5})
    assert config.learner.lr == 3e-4 and config.learner.gamma == LearnerConfig().gamma  # untouched sibling
    assert config.model.heads == 2 and config.model.hidden == ModelConfig().hidden
    assert config.causal.beta == 0.5 and config.run == TrainConfig().run
    again = build(TrainConfig, to_dict(config))  # config.json round trip
    assert again == config
    with pytest.raises(ConfigError, match=r"learner\.gamma"):
        override(TrainConfig(), {"learner.gamma": 2})


@pytest.mark.parametrize("setting,message", [
    ({"learner.n_step": 0}, r"learner\.n_step: must be >= 1"),
    ({"learner.gradient_steps": 0}, r"learner\.gradient_steps: must be >= 1"),
    ({"learner.collision_penalty": 5}, r"learner\.collision_penalty: must be <= 0"),
    ({"model.readout": "max"}, r"model\.readout: must be one of"),
    ({"learner.demo_gap_horizon": 0}, r"learner\.demo_gap_horizon: must be > 0"),
    ({"learner.lagrange_episodes": "some"}, r"learner\.lagrange_episodes: must be greedy or all"),
    # a renamed field names its new name, a retired one the commit that still has it
    ({"learner.guide_horizon": 4}, r"^learner\.guide_horizon: renamed to demo_gap_horizon$"),
    ({"learner.reset_every": 3000}, r"^learner\.reset_every: retired from the learner .*commit fc11c2c has it\)$"),
    ({"learner.prioritized": False}, r"^learner\.prioritized: retired"),  # even at its old default
])
def test_learner_options_name_the_field(setting, message):
    with pytest.raises(ConfigError, match=message):
        override(TrainConfig(), setting)


def test_scenario_overrides_name_section_and_field():
    scenario = load_scenario("left")
    with pytest.raises(ConfigError) as error:
        scenario.with_overrides(traffic__main_rate=-1)
    assert error.value.field == "traffic.main_rate"


def test_run_name_comes_from_the_resolved_config():
    scenario = load_scenario("left")
    assert run_name(make_train_config("cgrl", {}), scenario) == "sumo__left__cgrl__s0"
    plain = make_train_config("cgrl", {"seed": 4}, {"model.causal": "false"})
    assert model_name(plain) == "gcn-gat-d3qn" and run_name(plain, scenario) == "sumo__left__gcn-gat-d3qn__s4"
    odd = make_train_config("gcn-d3qn", {"preset": "table2"}, {"model.dueling": "false"})
    assert run_name(odd, scenario) == "sumo__left__gcn-double-dqn-table2__s0"
    custom = make_train_config("gat-d3qn", {}, {"learner.double": "false"})
    assert model_name(custom) == "gat-dueling-dqn"


@pytest.mark.parametrize("interval", ["1e-9", "0.05", "0.15"])
def test_a_decision_interval_below_or_between_steps_is_refused(interval):
    """1e-9 s would be 0 simulator steps a decision (an episode that never ends): below one
    step, or not a whole number of steps, is one error naming the field."""
    with pytest.raises(ConfigError, match="decision_interval"):
        build(EnvConfig, {"step_length": "0.1", "decision_interval": interval})


def test_an_experiment_file_names_the_line_and_field_of_a_bad_value(tmp_path):
    from cgrl_sumo.config import LearnerConfig, RunConfig, experiment_pairs, read_experiment
    from cgrl_sumo.errors import InputError

    classes = {"run": RunConfig, "learner": LearnerConfig}
    good = tmp_path / "good.toml"
    good.write_text('[run]\nmodel = "gcn-dqn"\nsnapshots = [250, 500]\n\n[learner]\nlr = 0.001\ndouble = false\n')
    data = read_experiment(good, classes)
    assert experiment_pairs(data) == ["run.model=gcn-dqn", "run.snapshots=250 500", "learner.lr=0.001", "learner.double=false"]
    cases = {
        '[run]\nseed = 1\n\n[learner]\nlr = "fast"\n': "line 5: learner.lr: cannot read 'fast' as float",
        '[run]\nseed = 1\n[lerner]\nlr = 1.0\n': "line 3: [lerner]: unknown section (known: run, learner)",
        '[learner]\n# a comment\ngamma = 0.9\nlrr = 1.0\n': "line 4: learner.lrr: unknown field",
        '[learner\nlr = 1\n': "--config: not valid TOML",
        '# no table\nlr = 0.1\n[learner]\n': "line 2: [lr]: unknown section",
        '[learner]\nlr = 0.1\nguide_distance = 3.0\n': "line 3: learner.guide_distance: renamed to demo_gap_distance",
    }
    for k, (text, message) in enumerate(cases.items()):
        bad = tmp_path / f"bad{k}.toml"
        bad.write_text(text)
        with pytest.raises(InputError) as error:
            read_experiment(bad, classes)
        assert str(error.value).startswith(f"{bad}: ") and message in str(error.value), str(error.value)


def test_an_experiment_text_reads_back_to_its_values(tmp_path):
    from cgrl_sumo.config import experiment_text, read_experiment

    sections = {"learner": {"lr": 0.000123456789, "double": False, "demo_pretrain": 7000}, "traffic": {"arm_rates": ["s_in=0"]}}
    path = tmp_path / "x.toml"
    path.write_text(experiment_text(sections, header="a header\nof two lines"))
    assert read_experiment(path, {"learner": LearnerConfig, "traffic": TrafficConfig}) == sections


def test_a_saved_run_reads_its_renamed_and_retired_learner_fields(tmp_path):
    """A config.json written before the learner's fields moved: a renamed field loads under its
    new name, a retired one at its value of no effect is dropped, and a run trained with a
    retired option is one line naming the field and the commit that has it."""
    import json

    from cgrl_sumo.errors import InputError
    from cgrl_sumo.learn.runs import read_run_config

    saved = {"train": to_dict(TrainConfig())}
    learner = saved["train"]["learner"]
    learner.pop("demo_gap_distance")
    learner |= {"guide_distance": 4.5, "guide": 0.0, "prioritized": False, "per_alpha": 0.3, "target_average": 1}
    (tmp_path / "config.json").write_text(json.dumps(saved))
    config, _ = read_run_config(tmp_path)
    assert config.learner.demo_gap_distance == 4.5 and config.learner == LearnerConfig(demo_gap_distance=4.5)
    learner["reset_every"] = 3000
    (tmp_path / "config.json").write_text(json.dumps(saved))
    with pytest.raises(InputError, match=r"config.json: learner\.reset_every: retired .*fc11c2c.*; this run was trained with it$"):
        read_run_config(tmp_path)
