"""The learner's optimiser: Adam on one flat tensor holding every parameter."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

__all__ = ["FlatAdam"]


class FlatAdam:
    """Adam (torch's fused kernel) on one flat tensor holding every parameter of ``module``.

    The module's parameters become views into the flat parameter and their ``.grad`` views
    into its gradient, so autograd accumulates into it in place; Adam's step, the gradient
    norm and the zeroing then run on one tensor each instead of one per parameter (28 for
    gcn-gat-d3qn), with the same maths. The module's ``state_dict``/``load_state_dict`` are
    unchanged (they copy in place).

    Not a ``torch.optim.Optimizer``: building one imports ``torch._dynamo`` (seconds of every
    process that trains), for nothing this optimiser uses. It keeps the
    interface the learner, the tests and the checkpoints use: ``param_groups``, ``state``
    keyed by the flat parameter, and ``torch.optim.Adam(fused=True)``'s ``state_dict``
    format, so checkpoints load either way; a per-parameter Adam state (checkpoints
    written before the flat parameter) loads by concatenating its moments in parameter order.
    """

    # torch.optim.Adam(fused=True)'s group entries besides lr and params, as its state_dict writes them
    DEFAULTS = {"betas": (0.9, 0.999), "eps": 1e-8, "weight_decay": 0, "amsgrad": False, "maximize": False, "foreach": None,
                "capturable": False, "differentiable": False, "fused": True, "decoupled_weight_decay": False}

    def __init__(self, module: torch.nn.Module, lr: float):
        params = list(module.parameters())
        flat = torch.nn.Parameter(torch.cat([p.detach().reshape(-1) for p in params]))
        flat.grad = torch.zeros_like(flat)
        self.offsets = np.cumsum([0] + [p.numel() for p in params[:-1]]).tolist()  # where each parameter starts
        for p, offset in zip(params, self.offsets):
            p.data = flat.data[offset : offset + p.numel()].view_as(p)
            p.grad = flat.grad[offset : offset + p.numel()].view_as(p)
        self.param_groups = [{"lr": lr, **self.DEFAULTS, "params": [flat]}]
        self.state: dict[Tensor, dict[str, Tensor]] = {}  # the flat parameter's step and moments, after the first step

    @property
    def flat(self) -> torch.nn.Parameter:
        return self.param_groups[0]["params"][0]

    def zero_grad(self, set_to_none: bool = False) -> None:
        """Zeroes the flat gradient in place (never None: the parameters' .grad are its views)."""
        self.flat.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """The call ``torch.optim.Adam(fused=True).step()`` makes for our one group and
        parameter, without its per-step Python bookkeeping (most of a step's time on
        a small network): the state starts as Adam's does (step 0 in float32, zero moments), then the
        step count moves by one and torch's fused kernel updates the parameter and moments."""
        group, flat = self.param_groups[0], self.flat
        state = self.state.get(flat)
        if state is None:
            state = self.state[flat] = {"step": torch.zeros((), dtype=torch.float32), "exp_avg": torch.zeros_like(flat),
                                        "exp_avg_sq": torch.zeros_like(flat)}
        state["step"] += 1
        torch._fused_adam_([flat], [flat.grad], [state["exp_avg"]], [state["exp_avg_sq"]], [], [state["step"]], amsgrad=False,
                           lr=group["lr"], beta1=group["betas"][0], beta2=group["betas"][1], weight_decay=0.0, eps=group["eps"],
                           maximize=False, grad_scale=None, found_inf=None)

    @torch.no_grad()
    def clip_grad_norm(self, max_norm: float) -> Tensor:
        """``torch.nn.utils.clip_grad_norm_`` on the flat gradient (the same maths in three ops):
        scales it by min(1, max_norm / (norm + 1e-6)); returns the norm before clipping."""
        grad = self.flat.grad
        norm = torch.linalg.vector_norm(grad)
        grad.mul_((max_norm / (norm + 1e-6)).clamp(max=1.0))
        return norm

    def state_dict(self) -> dict:
        """``torch.optim.Adam``'s format: the state under parameter index 0, the group's
        entries with ``params: [0]`` (the tensors are the optimiser's own, as torch's are)."""
        group = {k: v for k, v in self.param_groups[0].items() if k != "params"} | {"params": [0]}
        return {"state": {0: self.state[self.flat]} if self.state else {}, "param_groups": [group]}

    def load_state_dict(self, state_dict: dict) -> None:
        """Takes a state of this optimiser, of ``torch.optim.Adam`` over the flat parameter,
        or of ``torch.optim.Adam`` over the module's parameters; the group's hyperparameters
        come from it, as torch's ``load_state_dict`` takes them. The tensors are copied (torch
        would keep, and step, the given ones). A state of another shape, or with an option the
        step does not implement (amsgrad, maximize, weight decay): ValueError."""
        groups = state_dict["param_groups"]
        if len(groups) != 1:
            raise ValueError(f"optimizer: {len(groups)} parameter groups saved, 1 expected")
        group, saved = groups[0], state_dict["state"]
        unsupported = [key for key in ("amsgrad", "maximize", "weight_decay") if group.get(key)]
        if unsupported:
            raise ValueError(f"optimizer: {', '.join(unsupported)} set in the saved state; FlatAdam's step has none of them")
        flat = self.flat
        if len(group["params"]) == len(self.offsets) > 1:  # a per-parameter state: one moment per parameter
            per_param = [saved.get(k) for k in group["params"]]
            state = None
            if all(s is not None for s in per_param):
                state = {"step": per_param[0]["step"]} | {
                    key: torch.cat([s[key].reshape(-1) for s in per_param]) for key in ("exp_avg", "exp_avg_sq")}
        elif len(group["params"]) == 1:
            state = saved.get(group["params"][0])
        else:
            raise ValueError(f"optimizer: a parameter group of {len(group['params'])} parameters saved, "
                             f"1 or {len(self.offsets)} expected")
        if state is not None:
            for key in ("exp_avg", "exp_avg_sq"):
                if state[key].shape != flat.shape:
                    raise ValueError(f"optimizer: {key} has {state[key].numel()} entries, the parameters {flat.numel()}")
            state = {"step": state["step"].to(torch.float32).clone(),
                     "exp_avg": state["exp_avg"].to(flat.dtype).clone(), "exp_avg_sq": state["exp_avg_sq"].to(flat.dtype).clone()}
        self.param_groups = [{k: v for k, v in group.items() if k != "params"} | {"params": [flat]}]
        self.state = {} if state is None else {flat: state}
