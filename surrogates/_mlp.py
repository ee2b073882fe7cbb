"""A stacked ensemble of small MLPs: M members evaluated and trained as one batched network.

The members share no weights; stacking them as ``(M, fan_in, fan_out)`` tensors makes one
forward pass (``torch.baddbmm``) serve all of them, which is what keeps a what-if query under a
millisecond and training five members about as cheap as training one.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch

__all__ = ["StackedMLP", "train_stacked"]


class StackedMLP(torch.nn.Module):
    """``M`` independent MLPs ``[-1, 1]^d -> R`` with tanh hidden layers (smooth, so their
    input gradients are smooth too, which the Sobolev loss and the sampler's gradients need)."""

    def __init__(self, n_members: int, d_in: int, hidden: int, n_layers: int, seed: int):
        super().__init__()
        g = torch.Generator().manual_seed(int(seed))
        sizes = [d_in] + [hidden] * n_layers + [1]
        self.weights = torch.nn.ParameterList()
        self.biases = torch.nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = math.sqrt(6.0 / (fan_in + fan_out))  # Glorot uniform, suits tanh
            w = (torch.rand(n_members, fan_in, fan_out, generator=g, dtype=torch.float64) * 2 - 1)
            self.weights.append(torch.nn.Parameter(w * bound))
            self.biases.append(
                torch.nn.Parameter(torch.zeros(n_members, 1, fan_out, dtype=torch.float64))
            )
        self.n_members = n_members

    def float32_copy(self) -> StackedMLP:
        """A single-precision copy for large screening batches (about 2x the throughput; the
        rounding, ~1e-7 relative, is far below any surrogate's error)."""
        import copy

        twin = copy.deepcopy(self).float()
        for p in twin.parameters():
            p.requires_grad_(False)
        return twin

    def forward(self, u: torch.Tensor) -> torch.Tensor:
        """``u``: unit-box inputs ``(n, d)`` or per member ``(M, n, d)``; returns ``(M, n)``."""
        h = 2.0 * u - 1.0
        if h.dim() == 2:
            h = h.unsqueeze(0).expand(self.n_members, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = torch.tanh(h)
        return h.squeeze(-1)


def _member_loss(pred, target, mask, kind: str):
    if kind == "bce":
        err = torch.nn.functional.binary_cross_entropy_with_logits(
            pred, target.expand_as(pred), reduction="none"
        )
    else:
        err = (pred - target) ** 2
    return (err * mask).sum(dim=1) / mask.sum(dim=1).clamp_min(1.0)


def _train_val_losses(net, Ue, yt, Gt, mt, mv, kind: str, grad_weight: float):
    """Every member's (training, validation) loss on its own rows: the value loss, plus
    ``grad_weight`` times the mean squared input-gradient error when gradients ``Gt`` are
    given (their autograd graph kept, so that the training loss can be differentiated)."""
    if Gt is None:
        pred = net(Ue)
        return _member_loss(pred, yt, mt, kind), _member_loss(pred, yt, mv, kind)
    u = Ue.detach().requires_grad_(True)
    pred = net(u)
    (g,) = torch.autograd.grad(pred.sum(), u, create_graph=True)
    ge = ((g - Gt) ** 2).mean(dim=2)
    lt = _member_loss(pred, yt, mt, kind) + grad_weight * (ge * mt).sum(1) / mt.sum(1)
    lv = _member_loss(pred, yt, mv, kind) + grad_weight * (ge * mv).sum(1) / mv.sum(
        1).clamp_min(1.0)
    return lt, lv


def train_stacked(
    net: StackedMLP,
    U: np.ndarray,
    y: np.ndarray,
    G: np.ndarray | None,
    train_mask: np.ndarray,
    val_mask: np.ndarray,
    *,
    kind: str = "mse",
    max_iter: int = 1500,
    l2: float = 1e-3,
    patience: int = 200,
    grad_weight: float = 1.0,
    chunk: int = 25,
) -> dict:
    """Full-batch L-BFGS on every member at once, each with its own train/validation rows.

    Member loss: mean squared error (or logistic loss) on its training rows, plus, when ``G``
    is given, ``grad_weight`` times the mean squared error of the input gradients (a
    Sobolev-type loss: a sample with a gradient carries d + 1 data), plus ``l2`` times the sum
    of its squared weights (weight decay as a prior; biases are not decayed). On these small,
    noise-free tables a quasi-Newton method converged to the regularised optimum fits far
    better than a first-order optimiser on the same budget. Early stopping: the iterations run
    in chunks; after each chunk every member's validation loss is checked and each member keeps
    the weights of its best one; training ends when no member improved for ``patience``
    iterations.
    """
    Ut = torch.as_tensor(U, dtype=torch.float64)
    yt = torch.as_tensor(y, dtype=torch.float64).unsqueeze(0)
    Gt = None if G is None else torch.as_tensor(G, dtype=torch.float64).unsqueeze(0)
    mt = torch.as_tensor(train_mask, dtype=torch.float64)
    mv = torch.as_tensor(val_mask, dtype=torch.float64)
    has_val = bool(mv.sum(dim=1).min() > 0)
    M, n, d = net.n_members, Ut.shape[0], Ut.shape[1]
    Ue = Ut.unsqueeze(0).expand(M, n, d).clone()

    member_losses = functools.partial(_train_val_losses, net, Ue, yt, Gt, mt, mv, kind,
                                      grad_weight)

    def penalty():
        return sum((w**2).sum(dim=(1, 2)) for w in net.weights)

    opt = torch.optim.LBFGS(net.parameters(), lr=1.0, max_iter=chunk, history_size=50,
                            line_search_fn="strong_wolfe", tolerance_grad=1e-10,
                            tolerance_change=1e-14)

    def closure():
        opt.zero_grad(set_to_none=True)
        lt, _ = member_losses()
        loss = (lt + l2 * penalty()).sum()
        loss.backward()
        return loss

    best = torch.full((M,), float("inf"), dtype=torch.float64)
    best_state = [p.detach().clone() for p in net.parameters()]
    since = torch.zeros(M, dtype=torch.long)
    done = 0
    previous = None
    while done < max_iter:
        loss = float(opt.step(closure).detach())
        done += chunk
        if Gt is None:
            with torch.no_grad():
                lt, lv = member_losses()
        else:  # the Sobolev loss needs autograd for the input gradients
            lt, lv = (t.detach() for t in member_losses())
        score = lv if has_val else lt + l2 * penalty().detach()
        better = score < best * (1 - 1e-6)
        if better.any():
            best = torch.where(better, score, best)
            for p, s in zip(net.parameters(), best_state, strict=True):
                s[better] = p.detach()[better]
        since = torch.where(better, torch.zeros_like(since), since + chunk)
        if bool((since >= patience).all()):
            break
        if previous is not None and abs(previous - loss) <= 1e-13 * max(1.0, abs(loss)):
            break  # converged: L-BFGS made no progress over a whole chunk
        previous = loss
    with torch.no_grad():
        for p, s in zip(net.parameters(), best_state, strict=True):
            p.copy_(s)
    return {"iterations": done, "best_loss": best.tolist()}
