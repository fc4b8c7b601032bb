import signal
import subprocess
import sys

import pytest


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def interruptible():
    """``preexec_fn`` for a CLI subprocess the test will Ctrl-C: a shell's background job
    (``cmd &`` in a CI script) starts with SIGINT ignored, Python keeps an ignored SIGINT
    ignored, and the test would measure the shell instead of the CLI."""
    return _default_sigint


def run_cli(*args: str, check: bool = False, timeout: float = 600) -> subprocess.CompletedProcess:
    """Runs ``cgrl-sumo`` for real in a subprocess (one libsumo per process)."""
    done = subprocess.run(
        [sys.executable, "-m", "cgrl_sumo.cli", *args], capture_output=True, text=True, timeout=timeout
    )
    if check and done.returncode != 0:
        raise AssertionError(f"cgrl-sumo {' '.join(args)} failed:\n{done.stdout}\n{done.stderr}")
    return done


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def make():
    """make_env, closing every env at the end (libsumo allows one simulation per process)."""
    import cgrl_sumo

    envs = []

    def _make(**kwargs):
        env = cgrl_sumo.make_env(**kwargs)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
