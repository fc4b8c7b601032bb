"""The graph Q-network: encoder (GCN, GAT or GCN-GAT), masked mean pooling, two FC layers,
plain or dueling head (paper IV-B, V-B2). CGRL is the GCN-GAT network whose encoder runs
on the causal adjacency of :class:`~cgrl_sumo.learn.causal.vgae.CausalVGAE`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.learn.causal.objective import causal_objective
from cgrl_sumo.learn.causal.vgae import CausalOutputs, CausalVGAE
from cgrl_sumo.learn.nn.fused import FusedCausalVGAE, fused_causal_adjacency, fused_kernel, fused_q, fused_usable
from cgrl_sumo.learn.nn.layers import (
    DenseGATv2Conv,
    DenseGCN2Conv,
    DenseGCNConv,
    as_batch,
    attention_pairs,
    masked_mean,
    normalized_adjacency,
)


class GraphEncoder(nn.Module):
    """Node embeddings of one graph batch, by encoder kind.

    - ``gcn``: GCN -> ReLU+LayerNorm -> GCN.
    - ``gat``: GATv2 -> ReLU+LayerNorm -> GATv2 (heads concatenated).
    - ``gcn-gat`` (paper): GCNII -> ReLU+LayerNorm -> GCNII -> GATv2 -> ReLU+LayerNorm -> GATv2.

    All start from a linear projection of the 7 input features to ``hidden`` (GCNII needs
    x0 at the width of x).

    Shapes: features (B, N, 7), adjacency (B, N, N), mask (B, N) -> (B, N, hidden)
    """

    def __init__(self, config: ModelConfig, in_features: int = 7):
        super().__init__()
        self.kind = config.encoder
        H, heads = config.hidden, config.heads
        self.project = nn.Linear(in_features, H)
        self.norm_a = nn.LayerNorm(H)
        if self.kind == "gcn":
            self.conv_a, self.conv_b = DenseGCNConv(H, H), DenseGCNConv(H, H)
        if self.kind == "gcn-gat":
            self.conv_a = DenseGCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=1)
            self.conv_b = DenseGCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=2)
        if self.kind in ("gat", "gcn-gat"):
            self.gat_a = DenseGATv2Conv(H, H // heads, heads)
            self.gat_b = DenseGATv2Conv(H, H // heads, heads)
        if self.kind == "gcn-gat":
            self.norm_b = nn.LayerNorm(H)

    def fused_parameters(self) -> list[Tensor]:
        """The parameters in the order of ``fused.cpp``'s ``qnet_forward``."""
        def gat(layer: DenseGATv2Conv) -> list[Tensor]:
            return [layer.lin_l.weight, layer.lin_l.bias, layer.lin_r.weight, layer.lin_r.bias, layer.att, layer.bias]

        head = [self.project.weight, self.project.bias]
        norm_a = [self.norm_a.weight, self.norm_a.bias]
        if self.kind == "gcn":
            return head + [self.conv_a.weight, self.conv_a.bias] + norm_a + [self.conv_b.weight, self.conv_b.bias]
        if self.kind == "gat":
            return head + gat(self.gat_a) + norm_a + gat(self.gat_b)
        return (head + [self.conv_a.weight] + norm_a + [self.conv_b.weight] + gat(self.gat_a)
                + [self.norm_b.weight, self.norm_b.bias] + gat(self.gat_b))

    def fusable(self) -> bool:
        """Whether the fused kernel may run this encoder: no GATv2 layer keeps its attention
        (``inspect --relevance``) or was told to take the pure path."""
        layers = [getattr(self, name) for name in ("gat_a", "gat_b") if hasattr(self, name)]
        return all(layer.fused and not layer.keep_attention for layer in layers)

    def forward(self, features: Tensor, adjacency: Tensor, mask: Tensor, weighted: bool = True) -> Tensor:
        """``weighted=False`` promises a binary adjacency (the observed A): GATv2 then skips
        the log-weights of its logits. Only the last layer zeroes absent nodes: no present
        node reads an absent one, so the layers in between need not."""
        x = self.project(features)  # (B, N, H)
        if self.kind == "gcn":
            norm = normalized_adjacency(adjacency)
            x = self.norm_a(torch.relu(self.conv_a(x, norm)))
            return self.conv_b(x, norm, mask)
        pairs = attention_pairs(adjacency, weighted)  # shared by both GATv2 layers
        if self.kind == "gat":
            x = self.norm_a(torch.relu(self.gat_a(x, adjacency, pairs=pairs)))
            return self.gat_b(x, adjacency, mask, pairs)
        norm = normalized_adjacency(adjacency)
        x0 = x
        x = self.norm_a(torch.relu(self.conv_a(x, x0, norm)))
        x = self.conv_b(x, x0, norm)
        x = self.norm_b(torch.relu(self.gat_a(x, adjacency, pairs=pairs)))
        return self.gat_b(x, adjacency, mask, pairs)


class QOutputs(NamedTuple):
    """Q-values and, for CGRL, what its objective needs from the same forward pass."""

    q: Tensor  # (B, n_actions)
    causal: CausalOutputs | None  # None for the six baselines


class FusedInputs(NamedTuple):
    """What the fused ops read besides the graphs (:meth:`QNetwork.fused_inputs`)."""

    config: list[float]  # qnet_forward's cfg
    parameters: list[Tensor]  # the encoder's and head's, in its order
    vgae_config: list[float] | None  # vgae_forward's vcfg (CGRL)
    vgae_parameters: list[Tensor] | None


def _logged_terms(terms: Tensor, supervised: bool) -> dict[str, float]:
    """vgae_forward's (vgae, sparsity, spread, supervised) as the learner logs them (the
    supervised BCE for the supervised mask only, as causal_objective logs it)."""
    vgae, sparsity, spread, bce = terms.tolist()
    return {"sparsity": sparsity, "vgae": vgae, "spread": spread} | ({"supervised": bce} if supervised else {})


_EMPTY = torch.empty(0)


def _labels(config: CausalConfig, relevant: Tensor | None) -> Tensor:
    """The supervised mask's relevance labels for vgae_forward (empty for the gate mask)."""
    if config.mask != "supervised":
        return _EMPTY
    if relevant is None:
        raise ValueError("causal.mask=supervised needs the batch's relevance labels")
    return relevant.to(torch.float32)


class FusedUpdate(NamedTuple):
    """What :meth:`QNetwork.fused_update` hands back to the learner."""

    td_loss: Tensor  # ()
    loss: Tensor  # (): the TD loss, + beta * CGRL's objective
    errors: Tensor  # (B,) Q(s, a) - y, for prioritized replay's priorities
    terms: dict[str, float]  # CGRL's logged terms (empty for the baselines)


class QHead(nn.Module):
    """Two fully connected layers with ReLU, then a plain or dueling head (paper eq. 14).

    ``n_actions=None`` keeps the two FC layers only: the trunk under another library's heads
    (RLlib's, :mod:`cgrl_sumo.learn.rllib`), whose forward returns the FC layers' output.

    Shapes: graph embedding (B, hidden), or (B, 2 hidden) with the ego-mean readout -> Q (B, n_actions), or (B, fc_hidden)
    """

    def __init__(self, config: ModelConfig, n_actions: int | None = 3):
        super().__init__()
        self.dueling = config.dueling
        F_ = config.fc_hidden
        width = config.hidden * (2 if config.readout == "ego-mean" else 1)
        self.fc = nn.Sequential(nn.Linear(width, F_), nn.ReLU(), nn.Linear(F_, F_), nn.ReLU())
        self.outputs = n_actions is not None
        if not self.outputs:
            return
        if config.dueling:
            self.value, self.advantage = nn.Linear(F_, 1), nn.Linear(F_, n_actions)
        else:
            self.head = nn.Linear(F_, n_actions)

    def fused_parameters(self) -> list[Tensor]:
        """The parameters in the order of ``fused.cpp``'s ``qnet_forward``."""
        last = [self.value.weight, self.value.bias, self.advantage.weight, self.advantage.bias] if self.dueling else [
            self.head.weight, self.head.bias]
        return [self.fc[0].weight, self.fc[0].bias, self.fc[2].weight, self.fc[2].bias] + last

    def forward(self, embedding: Tensor) -> Tensor:
        latent = self.fc(embedding)  # (B, F)
        if not self.outputs:
            return latent
        if not self.dueling:
            return self.head(latent)
        advantage = self.advantage(latent)  # (B, A)
        return self.value(latent) + advantage - advantage.mean(1, keepdim=True)  # Q = V + A - mean_a A


def greedy_inputs(obs: dict) -> tuple[Tensor, Tensor]:
    """One env observation as a batch of one, cut after its last present row (the rows past
    it are padding), the arrays read in place."""
    present = np.flatnonzero(obs["features"][:, 0] > 0.5)
    n = int(present[-1]) + 1 if present.size else 1
    return as_batch({"features": obs["features"][:n], "adjacency": obs["adjacency"][:n, :n]})


class QNetwork(nn.Module):
    """Q(s, .) for the three actions from the graph observation.

    ``forward`` returns Q of shape (B, n_actions); ``forward_with_causal`` returns
    :class:`QOutputs`, Q plus the :class:`CausalOutputs` of a CGRL network (None for the
    others), each method one return type. The causal adjacency is decoded from the VGAE's
    posterior mean, in training and evaluation alike; the reparameterised sample (training
    mode only) enters the ELBO.

    Shapes: features (B, N, 7), adjacency (B, N, N) -> (B, n_actions)
    """

    def __init__(self, config: ModelConfig, causal: CausalConfig | None = None, in_features: int = 7, n_actions: int | None = 3,
                 fused: bool = True):
        super().__init__()
        self.config = config
        self.fused = fused  # run the encoder and head as one C++ op when the kernel is built and x is float32 (fused.py)
        self.vgae = None
        if config.causal and (causal or CausalConfig()).mask != "oracle":  # the oracle's A_c is the observation's (privileged) A
            self.vgae = CausalVGAE(in_features, causal or CausalConfig())
        self.encoder = GraphEncoder(config, in_features)
        self.head = QHead(config, n_actions)
        self._fused_cache: FusedInputs | None = None

    def fused_config(self) -> list[float]:
        """The scalars of ``fused.cpp``'s ``qnet_forward`` (its ``cfg``)."""
        e, c = self.encoder, self.config
        kind = ("gcn", "gat", "gcn-gat").index(e.kind)
        betas = (e.conv_a.beta, e.conv_b.beta) if e.kind == "gcn-gat" else (0.0, 0.0)
        slope = e.gat_a.negative_slope if e.kind != "gcn" else 0.2
        return [float(kind), float(c.heads), slope, e.norm_a.eps, c.gcnii_alpha, *betas,
                float(c.readout == "ego-mean"), float(c.dueling), float(self.vgae is not None)]

    def forward(self, features: Tensor, adjacency: Tensor, sample: bool | int | None = None) -> Tensor:
        sampling = self.training if sample is None else bool(sample)
        if not sampling and not torch.is_grad_enabled():  # the target's and the greedy forwards
            q = self._kernel_q(features, adjacency)
            if q is not None:
                return q
        return self.forward_with_causal(features, adjacency, sample).q

    def _kernel_q(self, features: Tensor, adjacency: Tensor) -> Tensor | None:
        """Q without sampling, straight from the fused kernels: for a baseline one call, for
        CGRL two (A_c, then Q on it). Only outside autograd; None where the kernels cannot run
        it (then :meth:`forward_with_causal` does)."""
        if not (self._fusable(features) if self.vgae is None else self._fused_causal(features, objective=False)):
            return None
        inputs, adjacency = self.fused_inputs(), adjacency.to(features.dtype)
        if self.vgae is not None:  # the encoder runs on A_c
            adjacency = fused_causal_adjacency(inputs.vgae_config, features, adjacency, inputs.vgae_parameters)
        return fused_kernel().qnet_forward(inputs.config, features, adjacency, inputs.parameters, False)[0]

    def fused_parameters(self) -> list[Tensor]:
        """The encoder's and the head's parameters in the order of ``fused.cpp``'s ``qnet_forward``."""
        return self.encoder.fused_parameters() + self.head.fused_parameters()

    def fused_inputs(self) -> FusedInputs:
        """The fused ops' scalars and parameter lists, built once: rebuilding them took a
        quarter of a batch-of-one greedy forward (28 module lookups and lists per call). The
        lists hold the modules' own Parameter objects, which the optimiser updates in place;
        a conversion (``.to``, ``.double``) or ``load_state_dict`` rebuilds them."""
        if self._fused_cache is None:
            vgae = self.vgae if self.vgae is not None and self.vgae.gate is not None else None  # the gate masks run fused
            self._fused_cache = FusedInputs(self.fused_config(), self.fused_parameters(),
                                            vgae.fused_config() if vgae is not None else None,
                                            vgae.fused_parameters() if vgae is not None else None)
        return self._fused_cache

    def _apply(self, fn, *args, **kwargs):
        self._fused_cache = None
        return super()._apply(fn, *args, **kwargs)

    def load_state_dict(self, *args, **kwargs):
        self._fused_cache = None
        return super().load_state_dict(*args, **kwargs)

    def _fusable(self, features: Tensor) -> bool:
        """Whether the encoder and head may run as the fused op on these features."""
        return self.fused and self.encoder.fusable() and fused_usable(features)

    def _fused_causal(self, features: Tensor, objective: bool) -> bool:
        """Whether CGRL's VGAE may run fused: a gate mask (the gate or the supervised one; with
        ``objective``, the training forward, lambda_info = 0 too), and the network's own fused conditions."""
        c = self.vgae.config
        usable = c.mask in ("gate", "supervised") and (c.lambda_info == 0 or not objective)
        return usable and self._fusable(features)

    def fused_step_usable(self, features: Tensor) -> bool:
        """Whether :meth:`fused_update` may run on these features: the fused kernel, and for
        CGRL the configuration its fused objective covers (a gate mask, lambda_info 0)."""
        return self._fusable(features) if self.vgae is None else self._fused_causal(features, objective=True)

    def fused_update(self, targets: list[QNetwork], batch, double: bool, beta: float) -> FusedUpdate:
        """One learner update up to the optimiser, as one kernel call outside autograd
        (``fused.cpp``'s ``dqn_update``): the TD target from ``targets`` (one network, or the
        mean of several), the Double DQN pick on s' by this network when ``double``, the
        training forward on s (CGRL: the same draws as :meth:`forward_with_objective`), dL/dQ
        of the TD loss and its backward, written into the parameters' ``.grad`` (which
        must exist, as FlatAdam's views do; overwritten, not accumulated); CGRL's objective
        enters at weight ``beta``. Call it where :meth:`fused_step_usable` holds for this
        network and every target. ``batch``: a cropped :class:`~cgrl_sumo.learn.replay.ReplayBatch`."""
        inputs, features = self.fused_inputs(), batch.features
        noise = uniforms = labels = _EMPTY
        vgae_config, vgae_parameters, target_vgaes = [], [], []
        if self.vgae is not None:  # CGRL: the training draws, made as forward_with_objective makes them
            noise, uniforms = self.vgae.draws(features.shape[0], batch.rows or features.shape[1])
            labels = _labels(self.vgae.config, batch.relevant)
            vgae_config, vgae_parameters = inputs.vgae_config, inputs.vgae_parameters
            target_vgaes = [target.fused_inputs().vgae_parameters for target in targets]
        weights = _EMPTY  # the kernel's importance weights: none, every row weighs 1 / B
        td_loss, loss, errors, logged = fused_kernel().dqn_update(
            inputs.config, vgae_config, features, batch.adjacency.to(features.dtype), batch.next_features,
            batch.next_adjacency.to(features.dtype), batch.actions, batch.rewards, batch.discount, batch.terminated, weights,
            inputs.parameters, vgae_parameters, [target.fused_inputs().parameters for target in targets], target_vgaes,
            noise, uniforms, labels, beta, double, [p.grad for p in inputs.parameters], [p.grad for p in vgae_parameters])
        terms = _logged_terms(logged, self.vgae.config.mask == "supervised") if self.vgae is not None else {}
        return FusedUpdate(td_loss, loss, errors, terms)

    def forward_with_objective(self, features: Tensor, adjacency: Tensor, rows: int | None = None,
                               relevant: Tensor | None = None):
        """CGRL's training forward, fused: Q with the training samples drawn for every graph,
        the causal objective (objective.py's, for the gate and supervised masks and
        lambda_info = 0) and its logged terms, as ``forward_with_causal(..., sample=True,
        rows=rows)`` followed by ``causal_objective(..., relevant)`` computes them (the same
        draws). None when it cannot run fused (the paper's mask, lambda_info > 0, a baseline,
        float64, no kernel): take that pair. ``relevant``: the supervised mask's labels.

        Shapes: features (B, N, F), adjacency (B, N, N), relevant (B, N) -> (Q (B, A), objective (), terms dict)"""
        if self.vgae is None or not self._fused_causal(features, objective=True):
            return None
        B, N = features.shape[:2]
        noise, uniforms = self.vgae.draws(B, rows or N)
        adjacency = adjacency.to(features.dtype)
        inputs = self.fused_inputs()
        labels = _labels(self.vgae.config, relevant)
        a_c, objective, terms = FusedCausalVGAE.apply(inputs.vgae_config, features, adjacency, noise, uniforms, labels,
                                                      *inputs.vgae_parameters)
        q = fused_q(inputs.config, features, a_c, inputs.parameters)
        return q, objective, _logged_terms(terms, self.vgae.config.mask == "supervised")

    def greedy_action(self, obs: dict) -> int:
        """argmax_a Q(obs, a) for one env observation: no autograd, no sampling (whatever the
        module's mode), the observation's arrays read in place. The learner's and the
        evaluation's greedy policy."""
        features, adjacency = greedy_inputs(obs)
        with torch.inference_mode():
            q = self._kernel_q(features, adjacency)  # the call forward() makes, without the module call
            if q is None:
                q = self(features, adjacency, sample=False)
            return int(q.argmax(1))

    def forward_with_causal(self, features: Tensor, adjacency: Tensor, sample: bool | int | None = None,
                            rows: int | None = None) -> QOutputs:
        """``sample``: whether CGRL's VGAE draws its training samples (the reparameterised Z
        and the gate's relaxed Bernoulli), True for every graph, an int k for the first k of
        the batch only (the learner's [s; s'] batch samples s alone); None: in training mode.
        ``rows``: the graphs' row count before a crop (:meth:`ReplayBatch.cropped`), so the
        samples drawn are those of the uncropped graphs."""
        causal, adjacency = self._causal(features, adjacency, sample, rows)
        if self._fusable(features):  # the same maths as below, one op (fused.cpp), which reads presence itself
            inputs = self.fused_inputs()
            return QOutputs(fused_q(inputs.config, features, adjacency.to(features.dtype), inputs.parameters), causal)
        embedding = self._embedding(features, adjacency, causal)
        return QOutputs(self.head(embedding), causal)  # (B, A)

    def training_forward(self, features: Tensor, adjacency: Tensor, rows: int | None = None,
                         relevant: Tensor | None = None) -> tuple[Tensor, Tensor | None, dict[str, float]]:
        """The learner's forward on s: Q with CGRL's training samples drawn for every graph,
        CGRL's objective (paper eq. 29, A* the greedy action of this Q) and its logged terms;
        one fused op where the kernels cover it (:meth:`forward_with_objective`), else the
        module path and :func:`~cgrl_sumo.learn.causal.objective.causal_objective`.
        ``rows``: as :meth:`forward_with_causal`'s; ``relevant``: the supervised mask's labels.

        Shapes: features (B, N, F), adjacency (B, N, N) -> (Q (B, A), objective () or None for
        the baselines, terms)"""
        fused = self.forward_with_objective(features, adjacency, rows=rows, relevant=relevant)
        if fused is not None:
            return fused
        q, causal = self.forward_with_causal(features, adjacency, sample=True, rows=rows)  # (B, A), CGRL's outputs or None
        if causal is None:
            return q, None, {}
        objective, terms = causal_objective(causal, q.detach().argmax(1), self.vgae.config, relevant)
        return q, objective, terms

    def _causal(self, features: Tensor, adjacency: Tensor, sample: bool | int | None, rows: int | None):
        """CGRL's VGAE outputs and the adjacency the encoder runs on (A_c); (None, A) for the baselines."""
        if self.vgae is None:
            return None, adjacency
        mask = features[..., 0] > 0.5  # (B, N) presence column
        causal = self.vgae(features, adjacency, mask, sample=self.training if sample is None else sample, rows=rows)
        return causal, causal.causal_adjacency

    def _embedding(self, features: Tensor, adjacency: Tensor, causal: CausalOutputs | None) -> Tensor:
        mask = features[..., 0] > 0.5 if causal is None else causal.mask
        nodes = self.encoder(features, adjacency, mask, weighted=self.vgae is not None)  # (B, N, H)
        embedding = masked_mean(nodes, mask)  # (B, H)
        if self.config.readout == "ego-mean":
            embedding = torch.cat([nodes[:, 0], embedding], dim=1)  # (B, 2H): row 0 is the ego
        return embedding
