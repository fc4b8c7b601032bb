"""The Q-network's settings (:class:`ModelConfig`, paper IV-B) and CGRL's causal module's
(:class:`CausalConfig`, paper IV-D)."""

from __future__ import annotations

from dataclasses import dataclass

from cgrl_sumo.config.checks import non_negative, positive, require

ENCODERS = ("gcn", "gat", "gcn-gat")
MASKS = ("paper", "gate", "supervised", "oracle")  # CausalConfig.mask
PRIVILEGED_MASKS = ("supervised", "oracle")  # read SUMO's relevance labels (training; the oracle also at evaluation)
READOUTS = ("mean", "ego-mean")  # ModelConfig.readout


@dataclass(frozen=True)
class ModelConfig:
    """The Q-network: encoder and head (paper IV-B, V-B2)."""

    encoder: str = "gcn-gat"  # one of ENCODERS
    dueling: bool = True  # Q = V + A - mean A (paper eq. 14)
    causal: bool = False  # CGRL: encoder runs on the causal adjacency A_c (paper IV-D)
    hidden: int = 64  # width of node embeddings
    heads: int = 4  # GATv2 heads, concatenated (hidden must divide by heads)
    fc_hidden: int = 128  # width of the two fully connected layers
    gcnii_alpha: float = 0.1  # GCNII initial-residual fraction alpha
    gcnii_lambda: float = 0.5  # GCNII identity-mapping strength: beta_l = log(lambda/l + 1)
    # Graph embedding fed to the FC layers: "mean" pools the present nodes (paper eq. 13);
    # "ego-mean" concatenates the ego's own node (row 0) to that mean.
    readout: str = "mean"

    def __post_init__(self) -> None:
        require(self.readout in READOUTS, "readout", f"must be one of {READOUTS}, got {self.readout!r}")
        require(self.encoder in ENCODERS, "encoder", f"must be one of {ENCODERS}, got {self.encoder!r}")
        require(self.hidden >= 1 and self.fc_hidden >= 1, "hidden", "must be >= 1")
        require(self.heads >= 1 and self.hidden % self.heads == 0, "heads", "must divide hidden")
        require(0.0 <= self.gcnii_alpha <= 1.0, "gcnii_alpha", "must be in [0, 1]")
        positive(self, "gcnii_lambda")
        require(not self.causal or self.encoder == "gcn-gat", "causal", "CGRL uses the gcn-gat encoder")


@dataclass(frozen=True)
class CausalConfig:
    """CGRL's causal module weights (docs/environment.md). Used only when ModelConfig.causal."""

    latent: int = 16  # L: VGAE latent width, split into z_causal | z_spurious
    causal_fraction: float = 0.5  # share of the latent that is z_causal
    vgae_hidden: int = 32  # width of the VGAE's first GCN layer
    beta: float = 1.0  # weight of the whole causal objective beside the TD loss (the paper adds it unweighted)
    # weight of the information terms -I(Z_c; A* | Z_s) + I(Z_c; Z_s) (paper eq. 29: 1; why the
    # default is 0: docs/design.md)
    lambda_info: float = 0.0
    lambda_vgae: float = 1.0  # lambda_1: weight of the VGAE's negative ELBO
    lambda_sparsity: float = 0.1  # lambda_2: weight of ||A_c||_1 / ||A||_1 (a gentle push: 1.0 empties A_c); paper mask only
    alpha: float = 1.01  # order of the matrix-based Renyi entropy
    # How A_c is decoded from Z_c (docs/design.md):
    # - "paper": sigma(Z_c Z_c^T) * A (eq. 27).
    # - "gate": a stochastic edge gate in the manner of GSAT (Miao et al., ICML 2022): an MLP
    #   on the layer-normalised [z_c,i | z_c,j] gives p_ij, so its scale is its own and not
    #   ||Z_c||'s; training samples a relaxed Bernoulli(p_ij) (binary concrete), evaluation
    #   uses p_ij; the regulariser is KL(Bernoulli(p) || Bernoulli(gate_prior)) per edge.
    # - "supervised": the gate trained with an auxiliary binary cross-entropy of the ego's
    #   p_0j to SUMO's relevance labels (stored with each transition at collection; learning
    #   with privileged information): nothing privileged at evaluation. SUMO backend only.
    # - "oracle": no VGAE; the ego's edges are exactly SUMO's relevant HVs (info["relevant"]),
    #   HV-HV edges as the graph rule gives them. Privileged at training AND evaluation: the
    #   upper bound of any mask, not a method. SUMO backend only.
    # The paper's CGRL is mask="paper", lambda_info=1 (a run whose config.json has no mask reads as that).
    mask: str = "gate"
    lambda_supervised: float = 1.0  # weight of the supervised mask's BCE to the relevance labels
    gate_prior: float = 0.7  # r: the gate's prior keep-probability (GSAT's default r = 0.7)
    lambda_gate: float = 1.0  # weight of the gate's KL(Bernoulli(p) || Bernoulli(r)) (GSAT's 1); in place of lambda_2
    gate_temperature: float = 1.0  # binary-concrete temperature of the training samples
    gate_hidden: int = 32  # width of the gate MLP

    def __post_init__(self) -> None:
        require(self.latent >= 2, "latent", "must be >= 2")
        require(0.0 < self.causal_fraction < 1.0, "causal_fraction", "must be in (0, 1)")
        n_causal = int(round(self.latent * self.causal_fraction))
        require(0 < n_causal < self.latent, "causal_fraction", "leaves an empty z_causal or z_spurious")
        require(self.vgae_hidden >= 1, "vgae_hidden", "must be >= 1")
        non_negative(self, "beta", "lambda_info", "lambda_vgae", "lambda_sparsity", "lambda_gate", "lambda_supervised")
        require(self.alpha > 0 and self.alpha != 1.0, "alpha", "must be > 0 and != 1")
        require(self.mask in MASKS, "mask", f"must be one of {MASKS}, got {self.mask!r}")
        require(0.0 < self.gate_prior < 1.0, "gate_prior", "must be in (0, 1)")
        positive(self, "gate_temperature")
        require(self.gate_hidden >= 1, "gate_hidden", "must be >= 1")

    @property
    def causal_dim(self) -> int:
        return int(round(self.latent * self.causal_fraction))


# learner.demo_policy: the policies that play demonstrations. "sumo": SUMO's own driver, a
