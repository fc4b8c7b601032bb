"""The ``gate`` mask trained on a constructed task selects (training, so slow; not a unit test)."""

import pytest

from cgrl_sumo.config import CausalConfig
from cgrl_sumo.learn.causal.probe import probe_mask


@pytest.mark.slow
def test_gate_ranks_the_neighbours_that_matter_on_a_constructed_task():
    """Trained on the star task's return (plus the causal objective without its
    information terms), A_c[ego, j] separates the HVs that enter the return from the ones
    that do not, though the two kinds differ in one feature only."""
    report = probe_mask(CausalConfig(mask="gate", lambda_info=0.0), steps=300, seed=0)
    assert report["auc"] > 0.85 and report["gap"] > 0.05
