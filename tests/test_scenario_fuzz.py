"""Fuzzing the scenario loader: mutated copies of a bundled XML either load or raise one
InputError line; never another exception (the CLI turns InputError into exit 2)."""

import random
import re

import pytest

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.scenario import NETWORK_DIR, SCENARIO_DIR, load_scenario

BASE = (SCENARIO_DIR / "left.xml").read_text().replace("../networks/", f"{NETWORK_DIR}/")
ATTRIBUTE = re.compile(r'\s(\w+)="([^"]*)"')
ELEMENT = re.compile(r"<(env|ego|traffic|reward|graph|net)\b[^>]*/>", re.S)
FIELD = re.compile(r"<\w+>|malformed XML")
GARBAGE = ["", "nan", "inf", "-1", "1e309", "0", "abc", "1 2 3", "&amp;", "\u00e9", "99999999999999999999", "-0.0", " "]


def mutate(text: str, rng: random.Random) -> str:
    kind = rng.choice(["drop attribute", "corrupt value", "duplicate attribute", "drop element", "duplicate element",
                       "random bytes", "truncate", "rename element"])
    attributes = list(ATTRIBUTE.finditer(text))
    elements = list(ELEMENT.finditer(text))
    if not attributes or not elements:  # a first mutation (a truncation) left nothing to pick from
        return text[: rng.randrange(len(text))] if text else text
    if kind == "drop attribute":
        m = rng.choice(attributes)
        return text[: m.start()] + text[m.end():]
    if kind == "corrupt value":
        m = rng.choice(attributes)
        return text[: m.start(2)] + rng.choice(GARBAGE) + text[m.end(2):]
    if kind == "duplicate attribute":
        m = rng.choice(attributes)
        return text[: m.end()] + m.group(0) + text[m.end():]
    if kind == "drop element":
        m = rng.choice(elements)
        return text[: m.start()] + text[m.end():]
    if kind == "duplicate element":
        m = rng.choice(elements)
        return text[: m.end()] + m.group(0) + text[m.end():]
    if kind == "random bytes":
        at = rng.randrange(len(text))
        noise = "".join(chr(rng.randrange(1, 0x2FF)) for _ in range(rng.randrange(1, 8)))
        return text[:at] + noise + text[at + rng.randrange(0, 4):]
    if kind == "truncate":
        return text[: rng.randrange(len(text))]
    m = rng.choice(elements)
    return text[: m.start() + 1] + "x" + text[m.start() + 1:]


def test_three_hundred_mutants_load_or_give_one_line(tmp_path):
    rng = random.Random(20261213)
    errors = 0
    for k in range(300):
        path = tmp_path / f"mutant{k}.xml"
        text = mutate(mutate(BASE, rng), rng) if k % 3 == 0 else mutate(BASE, rng)
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            load_scenario(path)
        except InputError as error:
            errors += 1
            line = str(error)
            assert "\n" not in line and line.strip(), (k, line)
            assert line.startswith(f"{path}: "), (k, line)  # it names the file at fault first
            assert FIELD.match(line[len(f"{path}: "):]), (k, line)  # then the element (and field), or the parser's message
    assert errors > 150  # most mutants are broken; the loader said so each time


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_mutants_through_the_cli_exit_2_without_traceback(tmp_path, cli, seed):
    rng = random.Random(seed)
    while True:  # a mutant that is really broken
        text = mutate(BASE, rng)
        path = tmp_path / "mutant.xml"
        path.write_text(text)
        try:
            load_scenario(path)
        except InputError:
            break
    done = cli("simulate", "--scenario", str(path), "--episodes", "1")
    assert done.returncode == 2 and "Traceback" not in done.stderr and done.stderr.count("\n") == 1, done.stderr
