"""Matrix-based Renyi alpha-entropy (Sanchez Giraldo, Rao & Principe, 2015), in bits.

For a batch of B samples, the Gram matrix K of a kernel over the samples, normalised as
A = K / tr(K), has eigenvalues lambda_i >= 0 summing to 1, and

    S_alpha(A) = log2(sum_i lambda_i^alpha) / (1 - alpha)            (paper eq. 23)

Joint entropies use the trace-normalised Hadamard (element-wise) product of the Gram
matrices, S(A_1, ..., A_k) = S(A_1 o ... o A_k / tr(A_1 o ... o A_k)). The paper writes a
Kronecker product (eq. 24); every reference estimator uses the Hadamard product, which is
what makes the joint entropy a function of the sample *pairs* (x_i, y_i): a Kronecker
product of two B x B Gram matrices is B^2 x B^2 and its entropy is S(A) + S(B) for any
data, which would make every mutual information zero.

Kernels: a Gaussian kernel exp(-|x_i - x_j|^2 / (2 sigma^2)) for real-valued rows, and a
delta kernel [y_i == y_j] for 1-D integer tensors (class labels such as actions).
Kernel width rule: sigma is the median of the pairwise Euclidean distances of the batch
(the median heuristic, Gretton et al. 2012), computed without gradient; when every row is
identical it falls back to 1. The rule is scale-invariant, so huge or tiny inputs give the
same entropy as unit-scale ones. Pass ``sigma`` to fix the width (e.g. for gradcheck).

Numerics: eigenvalues come from ``torch.linalg.eigvalsh`` in float64 and are clamped at 0;
the gradient of eigvalsh (V diag(g) V^T) involves no eigenvalue gaps, so repeated
eigenvalues (duplicated rows, constant inputs) keep gradients finite.

This module depends on torch only and can be used on its own.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "gram_matrix",
    "entropy_of_gram",
    "renyi_entropy",
    "renyi_joint_entropy",
    "renyi_mutual_information",
    "renyi_conditional_mutual_information",
]

DEFAULT_ALPHA = 1.01


def _as_rows(x: Tensor) -> Tensor:
    if x.dim() == 1:
        return x.unsqueeze(1)
    if x.dim() != 2:
        raise ValueError(f"expected a [B, D] tensor or 1-D labels, got shape {tuple(x.shape)}")
    return x


def median_width(x: Tensor) -> Tensor:
    """The kernel width of the median heuristic, without gradient. Shapes: x (B, D) -> ()."""
    with torch.no_grad():
        x = x.to(torch.float64)
        distances = torch.cdist(x, x)  # (B, B)
        B = x.shape[0]
        upper = distances[torch.triu_indices(B, B, 1, device=x.device).unbind()]
        upper = upper[upper > 0]
        if upper.numel() == 0:
            return torch.ones((), dtype=torch.float64, device=x.device)
        return upper.median()


def gram_matrix(x: Tensor, sigma: float | Tensor | None = None) -> Tensor:
    """Kernel Gram matrix of the rows of ``x`` in float64.

    Integer 1-D tensors (labels) use the delta kernel; anything else a Gaussian kernel of
    width ``sigma`` (median heuristic when None).

    Shapes: x (B, D) or (B,) -> (B, B)
    """
    if x.dim() == 1 and not torch.is_floating_point(x):
        return (x.unsqueeze(0) == x.unsqueeze(1)).to(torch.float64)
    rows = _as_rows(x).to(torch.float64)
    width = median_width(rows) if sigma is None else torch.as_tensor(sigma, dtype=torch.float64, device=rows.device)
    squared = (rows.unsqueeze(0) - rows.unsqueeze(1)).pow(2).sum(-1)  # (B, B); exact zeros on the diagonal
    return torch.exp(-squared / (2.0 * width**2))


def entropy_of_gram(*grams: Tensor, alpha: float = DEFAULT_ALPHA) -> Tensor:
    """S_alpha of the trace-normalised Hadamard product of one or more Gram matrices."""
    if alpha <= 0 or alpha == 1:
        raise ValueError(f"alpha must be > 0 and != 1, got {alpha}")
    product = grams[0]
    for gram in grams[1:]:
        product = product * gram
    normalised = product / torch.diagonal(product).sum()
    eigenvalues = torch.linalg.eigvalsh(normalised).clamp(min=0.0)
    return torch.log2(eigenvalues.pow(alpha).sum()) / (1.0 - alpha)


def renyi_entropy(x: Tensor, alpha: float = DEFAULT_ALPHA, sigma: float | None = None) -> Tensor:
    """S_alpha(x) in bits, between 0 (all rows identical) and log2(B)."""
    return entropy_of_gram(gram_matrix(x, sigma), alpha=alpha)


def renyi_joint_entropy(*xs: Tensor, alpha: float = DEFAULT_ALPHA, sigma: float | None = None) -> Tensor:
    """S_alpha(x_1, ..., x_k) in bits, from the Hadamard product of their Gram matrices."""
    if not xs:
        raise ValueError("needs at least one variable")
    return entropy_of_gram(*(gram_matrix(x, sigma) for x in xs), alpha=alpha)


def renyi_mutual_information(x: Tensor, y: Tensor, alpha: float = DEFAULT_ALPHA, sigma: float | None = None) -> Tensor:
    """I_alpha(x; y) = S(x) + S(y) - S(x, y) in bits (paper eq. 22)."""
    kx, ky = gram_matrix(x, sigma), gram_matrix(y, sigma)
    return entropy_of_gram(kx, alpha=alpha) + entropy_of_gram(ky, alpha=alpha) - entropy_of_gram(kx, ky, alpha=alpha)


def renyi_conditional_mutual_information(
    x: Tensor, y: Tensor, z: Tensor, alpha: float = DEFAULT_ALPHA, sigma: float | None = None
) -> Tensor:
    """I_alpha(x; y | z) = S(x, z) + S(y, z) - S(z) - S(x, y, z) in bits (paper eq. 26)."""
    kx, ky, kz = gram_matrix(x, sigma), gram_matrix(y, sigma), gram_matrix(z, sigma)
    return (
        entropy_of_gram(kx, kz, alpha=alpha)
        + entropy_of_gram(ky, kz, alpha=alpha)
        - entropy_of_gram(kz, alpha=alpha)
        - entropy_of_gram(kx, ky, kz, alpha=alpha)
    )

