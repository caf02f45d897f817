"""pointstyle.optim.minimise: the one optimiser loop (memo of evaluations, refresh, stops)."""

from __future__ import annotations

import math

import pytest
import torch

from pointstyle.optim import minimise


def _rosenbrock(x: torch.Tensor) -> torch.Tensor:
    return ((1 - x[:-1]) ** 2 + 100 * (x[1:] - x[:-1] ** 2) ** 2).sum()


def _counted(fn, x):
    calls = [0]

    def objective():
        calls[0] += 1
        return fn(x)

    return objective, calls


def _reference_lbfgs(x0: torch.Tensor, steps: int) -> tuple[torch.Tensor, list[float], int]:
    """torch's L-BFGS, one iteration per step, every evaluation made anew."""
    x = x0.clone().requires_grad_(True)
    opt = torch.optim.LBFGS([x], lr=1.0, max_iter=1, max_eval=25, history_size=20, line_search_fn="strong_wolfe",
                            tolerance_grad=0.0, tolerance_change=0.0)
    calls = [0]

    def closure():
        opt.zero_grad()
        calls[0] += 1
        loss = _rosenbrock(x)
        loss.backward()
        return loss

    with torch.no_grad():
        history = [float(_rosenbrock(x))]
    for _ in range(steps):
        opt.step(closure)
        with torch.no_grad():
            history.append(float(_rosenbrock(x)))
    return x.detach(), history, calls[0]


def test_lbfgs_reuses_evaluated_points_and_takes_the_same_steps():
    x0 = torch.tensor([-1.2, 1.0, -0.5, 0.8, 1.5], dtype=torch.float64)
    want_x, want_history, reference_calls = _reference_lbfgs(x0, 25)

    x = x0.clone().requires_grad_(True)
    objective, calls = _counted(_rosenbrock, x)
    run = minimise([x], objective, steps=25, lbfgs_restarts=False)

    assert torch.equal(x.detach(), want_x)  # the same trajectory, bit for bit
    assert run.history == pytest.approx(want_history, rel=0, abs=0)
    assert run.history[-1] < 0.1 * run.history[0]
    # the reference evaluates every step's start again, where the line search before it did (and
    # reads the loss after each step): the memo answers both, so only the first start and the
    # line-search trials are run
    assert calls[0] == run.evaluations == reference_calls - 25 + 1
    assert calls[0] < 1.5 * 25


def test_adam_evaluates_once_per_step_and_matches_a_plain_loop():
    x0 = torch.tensor([-1.2, 1.0, 0.3], dtype=torch.float64)
    x_ref = x0.clone().requires_grad_(True)
    opt = torch.optim.Adam([x_ref], lr=0.05)
    for _ in range(30):
        opt.zero_grad()
        _rosenbrock(x_ref).backward()
        opt.step()

    x = x0.clone().requires_grad_(True)
    objective, calls = _counted(_rosenbrock, x)
    run = minimise([x], objective, steps=30, optimizer="adam")
    assert torch.equal(x.detach(), x_ref.detach())
    assert len(run.history) == 31 and run.history[-1] < run.history[0]
    assert calls[0] == 31  # one per step and one for the loss after the last step (no extra forward pass)


def test_a_refresh_changes_the_objective_and_nothing_stale_is_reused():
    x = torch.tensor([3.0, -2.0], dtype=torch.float64, requires_grad=True)
    target = {"t": torch.zeros(2, dtype=torch.float64)}

    def objective():
        return ((x - target["t"]) ** 2).sum()

    def refresh(step: int) -> bool:
        if step == 5:
            target["t"] = torch.tensor([10.0, 10.0], dtype=torch.float64)
            return True
        return False

    run = minimise([x], objective, steps=12, refresh=refresh)
    assert torch.allclose(x.detach(), torch.tensor([10.0, 10.0], dtype=torch.float64), atol=1e-6)
    # the loss recorded at the refresh is that of the new objective at the old point (near 0 before)
    assert run.history[5] == pytest.approx(float(((torch.tensor([0.0, 0.0]) - 10.0) ** 2).sum()), rel=1e-3)


def test_a_non_finite_loss_keeps_the_last_finite_state():
    x = torch.tensor([0.5], dtype=torch.float64, requires_grad=True)

    def objective():  # finite for x < 1, then nan: Adam walks into it
        return torch.where(x < 1.0, -x, torch.full_like(x, math.nan)).sum()

    run = minimise([x], objective, steps=100, optimizer="adam", lr=0.1)
    assert run.stop_reason == "non-finite"
    assert 0.5 < float(x.detach()) < 1.0  # it moved, and the state kept is a finite one
    assert all(math.isfinite(v) for v in run.history)
