"""The one optimiser loop of pointstyle, shared by its own method and every iterative baseline.

:func:`minimise` runs L-BFGS (strong-Wolfe line search) or Adam over a list of
tensors, with what every caller needs and should not rewrite:

- a loss history (before the first step, then after each accepted step);
- early stop on a plateau (relative or absolute change over a window);
- non-finite losses or parameters: the last finite state is restored and the
  run ends with ``stop_reason="non-finite"``;
- L-BFGS restarts: when the line search finds no decrease (at a kink of a ReLU
  network) the step is undone and the optimiser's memory dropped; the third
  failure in a row ends the run (``"plateau"``);
- a ``refresh`` hook that may change the objective between steps (new random
  slices of a sliced Wasserstein loss); the optimiser then restarts;
- Ctrl-C: the state after the last completed step is kept and the run ends with
  ``stop_reason="interrupted"`` (the CLI then writes nothing);
- a tqdm progress bar with the loss;
- no evaluation twice: torch's L-BFGS evaluates the objective at the start of
  every step, where the previous step's line search already did, and the loop
  reads the loss after each step; both are answered from a memo of the last
  evaluations, keyed by the parameters' exact values (:class:`_Memo`). With one
  L-BFGS iteration per step this halves the network evaluations, and the
  trajectory is the same bytes.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Literal, Mapping, Optional, Sequence, Union

import torch
from tqdm.auto import tqdm

from .errors import ConfigError

__all__ = ["OptimResult", "minimise", "make_optimizer", "LBFGS"]

Objective = Callable[[], Union[torch.Tensor, Mapping[str, torch.Tensor]]]


@dataclass
class OptimResult:
    """What :func:`minimise` returns.

    Attributes:
        history: total loss before the first step, then after each accepted step.
        stop_reason: ``"steps"``, ``"plateau"``, ``"non-finite"`` or ``"interrupted"``.
        seconds: wall time of the loop.
        step_seconds: wall time of each accepted step.
        resets: L-BFGS restarts after a failed line search.
        evaluations: objective evaluations (line-search trials included; those answered from
            the memo of evaluated points are not counted).
    """

    history: list[float]
    stop_reason: str
    seconds: float
    step_seconds: list[float] = field(default_factory=list)
    resets: int = 0
    evaluations: int = 0


def _total(value: Union[torch.Tensor, Mapping[str, torch.Tensor]]) -> torch.Tensor:
    if isinstance(value, Mapping):
        terms = list(value.values())
        out = terms[0]
        for t in terms[1:]:  # a fixed order: the same bytes every run
            out = out + t
        return out
    return value


class LBFGS(torch.optim.LBFGS):
    """``torch.optim.LBFGS`` whose steps are the same bytes at any thread count.

    Torch's L-BFGS reduces its flat vectors (one entry per free variable) with
    ``dot`` and ``sum``; on the CPU those split by thread above about 8192
    entries, so the same problem takes other steps at 1 and at 2 threads. The
    vector algebra is cheap next to the objective, so this class runs the step
    on one thread and gives the objective (the closure: forward and backward)
    the caller's threads back while it is evaluated.
    """

    @torch.no_grad()
    def step(self, closure):  # type: ignore[override]
        threads = torch.get_num_threads()
        if threads == 1:
            return super().step(closure)

        def threaded_closure():
            torch.set_num_threads(threads)
            try:
                with torch.enable_grad():
                    return closure()
            finally:
                torch.set_num_threads(1)

        torch.set_num_threads(1)
        try:
            return super().step(threaded_closure)
        finally:
            torch.set_num_threads(threads)


def make_optimizer(params: Sequence[torch.Tensor], optimizer: str, lr: Optional[float] = None, *,
                   lbfgs_iter: int = 1, max_eval: Optional[int] = None,
                   history_size: int = 20) -> torch.optim.Optimizer:
    """L-BFGS with a strong-Wolfe line search (default lr 1.0) or Adam (default lr 0.05).

    ``max_eval`` defaults to ``25 * lbfgs_iter``: torch's default (1.25 x
    ``max_iter``) leaves a one-iteration step no room for its line search.
    The L-BFGS is :class:`LBFGS`: torch's, whose own vector algebra runs on one
    thread so that it gives the same bytes at any thread count.
    """
    if optimizer == "lbfgs":
        return LBFGS(list(params), lr=1.0 if lr is None else lr, max_iter=lbfgs_iter,
                     max_eval=max_eval or 25 * lbfgs_iter, history_size=history_size,
                     line_search_fn="strong_wolfe", tolerance_grad=0.0, tolerance_change=0.0)
    if optimizer == "adam":
        return torch.optim.Adam(list(params), lr=0.05 if lr is None else lr)
    raise ConfigError(f"optimizer must be 'lbfgs' or 'adam', got {optimizer!r}")


def minimise(
    params: Sequence[torch.Tensor],
    objective: Objective,
    *,
    steps: int,
    optimizer: Literal["lbfgs", "adam"] = "lbfgs",
    lr: Optional[float] = None,
    lbfgs_iter: int = 1,
    max_eval: Optional[int] = None,
    history_size: int = 20,
    tol: float = 0.0,
    patience: int = 5,
    tol_mode: Literal["relative", "absolute"] = "relative",
    schedule: Optional[Callable[[int], float]] = None,
    refresh: Optional[Callable[[int], bool]] = None,
    lbfgs_restarts: bool = True,
    keep_best: bool = False,
    progress: bool = False,
    desc: str = "optimise",
) -> OptimResult:
    """Minimise ``objective()`` over ``params`` (updated in place).

    Args:
        params: leaf tensors with ``requires_grad``.
        objective: returns the loss, or a mapping of loss terms that are summed
            (in their order).
        steps: optimiser steps at most (one ``optimizer.step``: ``lbfgs_iter``
            L-BFGS iterations, or one Adam step).
        optimizer: ``"lbfgs"`` or ``"adam"``.
        lr: learning rate (default 1.0 for L-BFGS, 0.05 for Adam).
        lbfgs_iter, max_eval, history_size: L-BFGS settings (see :func:`make_optimizer`).
        tol: plateau: stop when the loss improved by less than ``tol`` (times
            ``|old loss|`` with ``tol_mode="relative"``) over ``patience`` steps;
            0 disables the test.
        patience: steps of the plateau window.
        tol_mode: ``"relative"`` or ``"absolute"``.
        schedule: learning-rate factor of the step index (``LambdaLR``), Adam only.
        refresh: called before each step with its index; returns ``True`` when it
            changed the objective (the optimiser then restarts, the last history
            entry is re-evaluated and the plateau window starts again).
        lbfgs_restarts: undo an L-BFGS step that did not decrease the loss and
            restart from the gradient (the third such step in a row ends the run).
        keep_best: on a non-finite loss, restore the lowest-loss state evaluated so
            far (line-search trials included) instead of the state before the
            failing step (for a single long L-BFGS run, ``steps=1``).
        progress: show a progress bar.
        desc: its label.

    Returns:
        An :class:`OptimResult`; ``params`` hold the state after the last accepted step.
    """
    params = list(params)
    if not params:
        raise ConfigError("nothing to optimise: params is empty")

    def new_optimizer() -> torch.optim.Optimizer:
        return make_optimizer(params, optimizer, lr, lbfgs_iter=lbfgs_iter, max_eval=max_eval,
                              history_size=history_size)

    opt = new_optimizer()
    sched = torch.optim.lr_scheduler.LambdaLR(opt, schedule) if schedule is not None and optimizer == "adam" else None
    evaluations = [0]
    best: list = [math.inf, None]
    memo = _Memo(params)

    def closure() -> torch.Tensor:
        opt.zero_grad()
        hit = memo.find()
        if hit is not None:
            return memo.use(hit)
        loss = _total(objective())
        value = float(loss.detach())
        if not math.isfinite(value):
            raise _NonFinite
        if keep_best and value < best[0]:
            best[0], best[1] = value, [p.detach().clone() for p in params]
        loss.backward()
        evaluations[0] += 1
        memo.add(loss)
        return loss

    def value_now() -> float:
        # the loss at the current parameters, with its gradient kept in the memo: the next step's
        # first evaluation is at this very point (L-BFGS: already evaluated by the line search)
        memo.keep_current()
        try:
            with torch.enable_grad():
                return float(closure().detach())
        except _NonFinite:
            return math.nan

    history = [value_now()]
    step_seconds: list[float] = []
    stop_reason = "steps"
    resets = resets_in_a_row = 0
    window_start = 0
    t0 = time.perf_counter()
    bar = tqdm(range(steps), desc=desc, disable=not progress, leave=False)
    snapshot = [p.detach().clone() for p in params]
    try:
        for step in bar:
            if refresh is not None and step > 0 and refresh(step):
                opt = new_optimizer()
                if sched is not None:
                    sched = torch.optim.lr_scheduler.LambdaLR(opt, schedule, last_epoch=-1)
                memo.clear()  # a new objective: nothing evaluated so far holds
                history[-1] = value_now()
                window_start = len(history) - 1
            snapshot = [p.detach().clone() for p in params]
            t_step = time.perf_counter()
            try:
                opt.step(closure)
            except _NonFinite:
                stop_reason = "non-finite"
                _restore(params, best[1] if keep_best and best[1] is not None else snapshot)
                break
            value = value_now()
            if not math.isfinite(value) or not all(bool(torch.isfinite(p).all()) for p in params):
                stop_reason = "non-finite"
                _restore(params, snapshot)
                break
            if optimizer == "lbfgs" and lbfgs_restarts and value >= history[-1]:
                _restore(params, snapshot)
                if resets_in_a_row >= 2:
                    stop_reason = "plateau"
                    break
                resets_in_a_row += 1
                resets += 1
                opt = new_optimizer()
                continue
            resets_in_a_row = 0
            step_seconds.append(time.perf_counter() - t_step)
            if sched is not None:
                sched.step()
            history.append(value)
            bar.set_postfix(loss=f"{value:.4g}")
            if tol > 0 and len(history) - window_start > patience:
                old = history[-1 - patience]
                if old - value <= (tol * abs(old) if tol_mode == "relative" else tol):
                    stop_reason = "plateau"
                    break
    except KeyboardInterrupt:
        _restore(params, snapshot)  # the state after the last completed step
        stop_reason = "interrupted"
        warnings.warn(f"{desc}: interrupted after {len(history) - 1} step(s); returning the state so far",
                      stacklevel=2)
    finally:
        bar.close()
    return OptimResult(history, stop_reason, time.perf_counter() - t0, step_seconds, resets, evaluations[0])


class _Memo:
    """The objective's evaluations (loss, gradients) since the last accepted step, keyed by the
    parameters' exact values.

    The lookup compares every parameter with ``torch.equal``, which costs next to nothing beside
    a network evaluation; a hit gives back the stored loss and a copy of the stored gradients, the
    same bytes a new evaluation would give for a deterministic objective. An objective that
    changes between steps must say so through ``refresh`` (the memo is then cleared).
    At most :attr:`KEEP` entries are held (each a copy of the parameters and gradients), so a long
    line search on a large problem does not hold 25 copies; a point that fell out is evaluated again.
    """

    KEEP = 4

    def __init__(self, params: Sequence[torch.Tensor]) -> None:
        self.params = list(params)
        self.entries: list[tuple[list[torch.Tensor], torch.Tensor, list[Optional[torch.Tensor]]]] = []

    def find(self) -> Optional[int]:
        for i in range(len(self.entries) - 1, -1, -1):
            if all(torch.equal(p, x) for p, x in zip(self.params, self.entries[i][0])):
                return i
        return None

    def use(self, i: int) -> torch.Tensor:
        _, loss, grads = self.entries[i]
        for p, g in zip(self.params, grads):
            p.grad = None if g is None else g.clone()
        return loss

    def add(self, loss: torch.Tensor) -> None:
        if len(self.entries) >= self.KEEP:  # a long line search: its earliest trials are the least likely kept
            self.entries.pop(0)
        self.entries.append(([p.detach().clone() for p in self.params], loss.detach(),
                             [None if p.grad is None else p.grad.detach().clone() for p in self.params]))

    def keep_current(self) -> None:
        """Drop every entry but the one at the current parameters (if any)."""
        i = self.find()
        self.entries = [] if i is None else [self.entries[i]]

    def clear(self) -> None:
        self.entries = []


class _NonFinite(ArithmeticError):
    """A loss evaluation was not finite (ends the run; never leaves this module)."""


def _restore(params: Sequence[torch.Tensor], values: Sequence[torch.Tensor]) -> None:
    with torch.no_grad():
        for p, v in zip(params, values):
            p.copy_(v)
