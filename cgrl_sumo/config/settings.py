"""``--set SECTION.FIELD=VALUE``: the command line's settings, split by section."""

from __future__ import annotations

from cgrl_sumo.config.run import SCENARIO_SECTIONS, TRAIN_SECTIONS


def split_settings(pairs: list[str], train: bool = False) -> tuple[dict, dict]:
    """``SECTION.FIELD=VALUE`` pairs split into train settings (``learner.lr``) and scenario
    overrides (``traffic__main_rate``); a pair naming no known section is an InputError."""
    from cgrl_sumo.errors import InputError

    settings, scenario = {}, {}
    sections = tuple(SCENARIO_SECTIONS) + (TRAIN_SECTIONS if train else ())
    for pair in pairs:
        key, sep, value = pair.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or section not in sections or not name:
            raise InputError(f"--set {pair}: expected SECTION.FIELD=VALUE (sections: {', '.join(sections)})")
        if section in SCENARIO_SECTIONS:
            scenario[f"{section}__{name}"] = value.strip()
        else:
            settings[key.strip()] = value.strip()
    return settings, scenario
