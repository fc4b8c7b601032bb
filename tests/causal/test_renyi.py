"""Matrix-based Renyi estimators against known answers (cgrl_sumo.learn.causal)."""

import math

import pytest
import torch

from cgrl_sumo.learn.causal import renyi_conditional_mutual_information as cmi
from cgrl_sumo.learn.causal import renyi_entropy as entropy
from cgrl_sumo.learn.causal import renyi_joint_entropy as joint
from cgrl_sumo.learn.causal import renyi_mutual_information as mi

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess

g = torch.Generator().manual_seed(0)


def randn(*shape, dtype=torch.float64):
    return torch.randn(*shape, generator=g, dtype=dtype)


def test_identical_rows_have_zero_entropy_and_bound_is_log2_b():
    assert entropy(torch.ones(32, 3)).item() == pytest.approx(0.0, abs=1e-9)
    for B in (2, 16, 64):
        assert entropy(randn(B, 4)).item() <= math.log2(B) + 1e-9
    assert entropy(randn(16, 4) * 1e3, sigma=1.0).item() == pytest.approx(math.log2(16), abs=1e-3)  # far apart


def test_distinct_rows_carry_more_entropy_than_duplicated():
    x = randn(32, 3)
    duplicated = x.clone()
    duplicated[4:] = x[0]  # 28 of 32 rows the same
    assert entropy(x) > entropy(duplicated) + 0.5


def test_labels_use_a_delta_kernel():
    labels = torch.tensor([0, 0, 1, 1, 2, 2, 2, 2])
    # eigenvalues 1/4, 1/4, 1/2: close to the Shannon entropy 1.5 bits at alpha = 1.01
    assert entropy(labels).item() == pytest.approx(1.5, abs=0.01)
    assert entropy(torch.zeros(5, dtype=torch.long)).item() == pytest.approx(0.0, abs=1e-9)


def test_mutual_information_symmetric_non_negative_and_below_marginal():
    for seed in range(5):
        x, y = randn(40, 2), randn(40, 3)
        y = y + 0.5 * seed * x.sum(1, keepdim=True)
        assert mi(x, y).item() == pytest.approx(mi(y, x).item(), abs=1e-9)
        assert mi(x, y).item() >= -1e-6
        assert mi(x, x).item() <= entropy(x).item() + 1e-9
        assert joint(x, y).item() >= max(entropy(x).item(), entropy(y).item()) - 1e-9


def test_dependence_orders_mutual_information():
    x = randn(256, 1)
    independent = randn(256, 1)
    smooth = torch.sinh(x) + x  # smooth and invertible
    assert mi(x, independent).item() < 0.5 * mi(x, smooth).item()


def test_conditional_mutual_information_orders_dependence_beyond_z():
    z = randn(256, 1)
    x = z + 0.3 * randn(256, 1)
    y_given_z = z + 0.3 * randn(256, 1)  # x and y independent given z
    y_beyond = z + x + 0.1 * randn(256, 1)  # y depends on x beyond z
    assert cmi(x, y_given_z, z).item() < 0.5 * cmi(x, y_beyond, z).item()
    actions = (x[:, 0] > 0).long()  # labels work as a variable too
    assert cmi(x, actions, z).item() > cmi(y_given_z, actions, z).item()


@pytest.mark.parametrize(
    "x",
    [
        torch.ones(16, 3),  # constant
        torch.cat([torch.ones(8, 3), torch.zeros(8, 3)]),  # duplicated rows
        torch.randn(1, 3),
        torch.randn(2, 3),
        torch.randn(16, 3) * 1e6,
        torch.randn(16, 3) * 1e-6,
    ],
    ids=["constant", "duplicated", "B1", "B2", "huge", "tiny"],
)
def test_no_nan_or_inf_in_values_or_gradients(x):
    x = x.double().requires_grad_(True)
    y = (x.detach() * 2 + 1).requires_grad_(True)
    z = torch.randn_like(x).requires_grad_(True)
    labels = torch.arange(x.shape[0]) % 2
    values = [entropy(x), joint(x, y), mi(x, y), cmi(x, y, z), cmi(x, labels, z)]
    total = sum(values)
    total.backward()
    assert all(torch.isfinite(v) for v in values)
    for t in (x, y, z):
        assert torch.isfinite(t.grad).all()


def test_scale_invariant_width_rule():
    x = randn(32, 3)
    assert entropy(x * 1e5).item() == pytest.approx(entropy(x).item(), abs=1e-6)


def test_gradcheck_float64():
    x = randn(6, 2).requires_grad_(True)
    y = randn(6, 2).requires_grad_(True)
    z = randn(6, 1).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: entropy(a, sigma=1.3), (x,))
    assert torch.autograd.gradcheck(lambda a, b: mi(a, b, sigma=1.3), (x, y))
    assert torch.autograd.gradcheck(lambda a, b, c: cmi(a, b, c, sigma=1.3), (x, y, z))


def test_float32_inputs_and_bad_shapes():
    assert torch.isfinite(entropy(torch.randn(8, 3)))
    with pytest.raises(ValueError):
        entropy(torch.randn(2, 3, 4))
