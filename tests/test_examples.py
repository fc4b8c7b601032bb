"""The scripts in examples/ run as their docstrings say, at a tiny budget, each in its own
process (one libsumo per process)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=600, cwd=cwd)
    assert done.returncode == 0, f"{name}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_the_python_api_example_trains_and_evaluates(tmp_path):
    out = run_example("python_api.py", "--episodes", "3", "--eval-episodes", "3", "--out", "runs", cwd=tmp_path)
    assert "gap rule, episode seed 0" in out and "3 held-out episodes" in out
    assert (tmp_path / "runs" / "sumo__left__gcn-gat-d3qn__s0" / "config.toml").is_file()


def test_the_sb3_example_trains_evaluates_on_a_second_env_and_records_a_video(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("moviepy")
    out = run_example("sb3_dqn.py", "--timesteps", "60", "--eval-freq", "20", "--out", "sb3", cwd=tmp_path)
    assert "evaluations at steps [20, 40, 60]" in out, out
    assert (tmp_path / "sb3" / "dqn.zip").is_file() and list((tmp_path / "sb3" / "video").glob("*.mp4"))


@pytest.mark.slow
def test_the_rllib_example_trains_the_graph_network_and_evaluates_its_greedy_policy(tmp_path):
    pytest.importorskip("ray.rllib")
    out = run_example("rllib_dqn.py", "--episodes", "15", "--eval-episodes", "3", "--learning-starts", "16", cwd=tmp_path)
    assert "RLlib DQN gcn-gat-d3qn" in out and "3 held-out episodes" in out, out
