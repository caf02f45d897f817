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


def _adam_states(x0: float, lr: float, steps: int, bound: float) -> list[float]:
    """Plain Adam on ``-x``, stopped before the first state at or past ``bound``."""
    x = torch.tensor([x0], dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=lr)
    states = [float(x.detach())]
    for _ in range(steps):
        opt.zero_grad()
        (-x).sum().backward()
        opt.step()
        if float(x.detach()) >= bound:
            break
        states.append(float(x.detach()))
    return states


def test_a_non_finite_loss_keeps_the_last_finite_state():
    x = torch.tensor([0.5], dtype=torch.float64, requires_grad=True)

    def objective():  # finite for x < 1, then nan: Adam walks into it
        return torch.where(x < 1.0, -x, torch.full_like(x, math.nan)).sum()

    run = minimise([x], objective, steps=100, optimizer="adam", lr=0.1)
    want = _adam_states(0.5, 0.1, 100, 1.0)
    assert run.stop_reason == "non-finite"
    assert float(x.detach()) == want[-1]  # the state before the step that left the finite region
    assert run.history == [-v for v in want]  # every accepted state, none after


def test_keep_best_restores_the_lowest_loss_evaluated_in_a_long_run():
    """One long L-BFGS run (steps=1) whose line search steps into NaN: ``keep_best`` restores the best point
    evaluated (line-search trials included); without it, the state before the step (here the start)."""
    def run(keep_best: bool) -> tuple[torch.Tensor, list, object]:
        x = torch.tensor([0.0, 0.0], dtype=torch.float64, requires_grad=True)
        seen: list = []

        def objective():
            value = torch.where(x.detach().abs().max() < 1.5, ((x - 2.0) ** 2).sum(), torch.tensor(math.nan,
                                dtype=torch.float64)) + 0 * x.sum()
            seen.append((float(value.detach()), x.detach().clone()))
            return value

        out = minimise([x], objective, steps=1, lbfgs_iter=30, lbfgs_restarts=False, keep_best=keep_best)
        return x.detach(), seen, out

    x, seen, out = run(keep_best=True)
    assert out.stop_reason == "non-finite" and any(math.isnan(v) for v, _ in seen)
    best_value, best_x = min(((v, p) for v, p in seen if math.isfinite(v)), key=lambda t: t[0])
    assert best_value < 8.0 and torch.equal(x, best_x)  # moved towards (2, 2), to the best point seen
    x_plain, _, out_plain = run(keep_best=False)
    assert out_plain.stop_reason == "non-finite" and torch.equal(x_plain, torch.zeros(2, dtype=torch.float64))


def test_a_line_search_without_decrease_restarts_and_the_third_in_a_row_ends_the_run(monkeypatch):
    """No decrease (a flat objective: L-BFGS takes no step): the step is undone and a new optimiser made;
    the third failure in a row stops with "plateau". Without restarts every step is taken."""
    import pointstyle.optim as optim_module

    made = [0]
    real = optim_module.make_optimizer

    def counting(*args, **kwargs):
        made[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(optim_module, "make_optimizer", counting)
    x = torch.tensor([1.0, -2.0], dtype=torch.float64, requires_grad=True)

    def flat():
        return (0.0 * x).sum() + 1.0

    run = minimise([x], flat, steps=10)
    assert run.stop_reason == "plateau" and run.resets == 2 and made[0] == 3  # the first, then one per restart
    assert run.history == [1.0] and run.step_seconds == []  # no step was accepted
    assert torch.equal(x.detach(), torch.tensor([1.0, -2.0], dtype=torch.float64))
    run = minimise([x], flat, steps=4, lbfgs_restarts=False)
    assert run.stop_reason == "steps" and run.resets == 0 and run.history == [1.0] * 5


def test_a_restart_keeps_a_run_going_after_one_failed_step():
    """A first step without decrease (the objective is flat until step 1 changes it) is undone and counted;
    the run then goes on from the same point, with a fresh optimiser, to the minimum."""
    x = torch.tensor([3.0], dtype=torch.float64, requires_grad=True)
    flat = {"on": True}

    def objective():
        if flat["on"]:  # no slope: L-BFGS takes no step
            return (0.0 * x).sum() + 4.0
        return ((x - 1.0) ** 2).sum()

    def refresh(step: int) -> bool:
        if step == 1:
            flat["on"] = False
            return True  # a new objective: the memo is dropped
        return False

    run = minimise([x], objective, steps=8, refresh=refresh)
    assert run.history[0] == 4.0 and len(run.history) >= 3  # steps accepted after the failed first one
    assert abs(float(x.detach()) - 1.0) < 1e-6 and run.history[-1] < 1e-10
    # one restart at the start, then two at the minimum (no decrease left) before the third ends the run
    assert run.resets == 3 and run.stop_reason == "plateau"


def test_plateau_stops_when_the_window_improves_by_less_than_tol():
    x = torch.tensor([3.0], dtype=torch.float64, requires_grad=True)
    run = minimise([x], lambda: ((x - 1.0) ** 2).sum() + 1.0, steps=500, optimizer="adam", lr=0.01, tol=0.02,
                   patience=5)
    h = run.history
    assert run.stop_reason == "plateau" and 6 < len(h) < 501

    def flat(i: int) -> bool:  # the rule at history index i: improvement over the window below tol of the old loss
        return h[i - 5] - h[i] <= 0.02 * abs(h[i - 5])

    assert flat(len(h) - 1) and not any(flat(i) for i in range(5, len(h) - 1))
    x2 = torch.tensor([3.0], dtype=torch.float64, requires_grad=True)
    assert len(minimise([x2], lambda: ((x2 - 1.0) ** 2).sum(), steps=50, optimizer="adam", lr=0.01).history) == 51


def test_an_interrupt_keeps_the_state_after_the_last_completed_step():
    x_ref = torch.tensor([3.0, -1.0], dtype=torch.float64, requires_grad=True)
    ref = minimise([x_ref], lambda: ((x_ref - 1.0) ** 2).sum(), steps=6, optimizer="adam", lr=0.1)

    x = torch.tensor([3.0, -1.0], dtype=torch.float64, requires_grad=True)
    calls = [0]

    def objective():
        calls[0] += 1
        if calls[0] == 5:  # Ctrl-C during the loss read after the 4th step
            raise KeyboardInterrupt
        return ((x - 1.0) ** 2).sum()

    with pytest.warns(UserWarning, match="interrupted after 3 step"):
        run = minimise([x], objective, steps=10, optimizer="adam", lr=0.1)
    assert run.stop_reason == "interrupted" and run.history == ref.history[:4]
    x_3 = torch.tensor([3.0, -1.0], dtype=torch.float64, requires_grad=True)
    minimise([x_3], lambda: ((x_3 - 1.0) ** 2).sum(), steps=3, optimizer="adam", lr=0.1)
    assert torch.equal(x.detach(), x_3.detach())  # the state after the 3rd step, not a half-taken 4th
