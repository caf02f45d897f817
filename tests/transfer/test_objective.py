"""pointstyle.transfer.objective: each loss term against its formula, their weights, order and redraws."""

from __future__ import annotations

import pytest
import torch

from pointstyle import StyleConfig
from pointstyle.errors import ConfigError
from pointstyle.transfer.objective import Objective, laplacian_sq, neighbour_mean_sq, style_term


def _feats(seed: int, n: int = 120, c: int = 8) -> torch.Tensor:
    return torch.rand(n, c, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


@pytest.mark.parametrize("kind", ["gram", "swd", "gram+swd", "nnfm", "chamfer", "hausdorff", "sum"])
def test_a_style_term_is_zero_on_the_style_and_scale_free(kind):
    """Each tap's loss is divided by the style's own scale: scaling both feature sets by 10 changes nothing
    (so taps of different magnitude weigh alike), and the style against itself costs (about) nothing."""
    cfg = StyleConfig()
    s, x = _feats(0), _feats(1)
    loss, scaled = style_term(kind, s, cfg, 0, len(x)), style_term(kind, 10 * s, cfg, 0, len(x))
    a, b = float(loss(x)), float(scaled(10 * x))
    assert a > 0 and b == pytest.approx(a, rel=1e-5, abs=1e-9)
    if kind in ("gram", "swd", "chamfer", "hausdorff", "sum", "gram+swd", "nnfm"):
        assert float(style_term(kind, s, cfg, 0, len(s))(s)) == pytest.approx(0.0, abs=1e-9)


def test_sliced_wasserstein_terms_change_with_the_round_and_gram_does_not():
    cfg = StyleConfig()
    s, x = _feats(0), _feats(1)
    assert float(style_term("swd", s, cfg, 0, 120)(x)) != float(style_term("swd", s, cfg, 1, 120)(x))
    assert float(style_term("gram", s, cfg, 0)(x)) == float(style_term("gram", s, cfg, 1)(x))
    with pytest.raises(ConfigError, match="style_loss must be one of"):
        style_term("l1", s, cfg)


def test_smoothness_terms_against_their_formulas():
    g = torch.Generator().manual_seed(0)
    v = torch.rand(30, 3, generator=g, dtype=torch.float64)
    nbr = torch.randint(0, 30, (30, 4), generator=g)
    want_mean_sq = sum(float(((v[i] - v[j]) ** 2).sum()) for i in range(30) for j in nbr[i]) / (30 * 4)
    assert float(neighbour_mean_sq(v, nbr)) == pytest.approx(want_mean_sq, rel=1e-12)
    want_lap = sum(float(((v[i] - v[nbr[i]].mean(0)) ** 2).sum()) for i in range(30)) / 30
    assert float(laplacian_sq(v, nbr)) == pytest.approx(want_lap, rel=1e-12)
    assert float(laplacian_sq(torch.ones(30, 3, dtype=torch.float64), nbr)) == 0.0  # a rigid shift costs nothing


def _objective(**fields) -> tuple[Objective, dict, dict]:
    cfg = StyleConfig(**{"palette_weight": 2.0, **fields})
    layers = ["a", "b"]
    style = {"a": _feats(0), "b": _feats(1, 60, 4)}
    content = {"a": _feats(2), "b": _feats(3, 60, 4)}
    rgb = torch.rand(200, 3, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    return Objective(cfg, layers, cfg.resolved_style_loss() if cfg.network else "gram", "a", style, content, rgb,
                     120, torch.device("cpu")), style, content


def test_the_objective_weighs_each_term_and_sums_them_in_a_fixed_order():
    obj, style, content = _objective(layer_weights={"b": 0.5}, style_weight=3.0, content_weight=2.0,
                                     smooth_weight=1.5)
    rgb = torch.rand(120, 3, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    nbr = torch.randint(0, 120, (120, 8), generator=torch.Generator().manual_seed(6))
    feats = {"a": _feats(7), "b": _feats(8, 60, 4)}
    out = obj(rgb, feats, nbr=nbr)
    assert list(out) == ["range", "style/a", "style/b", "palette", "content", "smooth"]
    assert float(out["range"]) == 0.0  # colours inside [0, 1]
    cfg = obj.cfg
    assert float(out["style/a"]) == pytest.approx(3.0 * float(style_term("gram", style["a"], cfg)(feats["a"])))
    assert float(out["style/b"]) == pytest.approx(3.0 * 0.5 * float(style_term("gram", style["b"], cfg)(feats["b"])))
    assert float(out["smooth"]) == pytest.approx(1.5 * float(neighbour_mean_sq(rgb, nbr)))
    norm = float((content["a"] ** 2).mean())
    assert float(out["content"]) == pytest.approx(2.0 * float(((feats["a"] - content["a"]) ** 2).mean()) / norm)
    assert float(obj(rgb, content)["content"]) == 0.0  # the content's own features cost no content
    assert float(obj(rgb.clamp(0, 1) + 0.5, feats)["range"]) > 0  # out of range is penalised


def test_a_zero_weight_tap_and_palette_leave_no_term():
    obj, _, _ = _objective(layer_weights={"a": 0.0}, palette_weight=0.0)
    out = obj(torch.rand(120, 3, dtype=torch.float64), {"a": _feats(7), "b": _feats(8, 60, 4)})
    assert list(out) == ["range", "style/b"]


def test_offset_terms_appear_with_offsets_and_vanish_at_rest():
    obj, _, _ = _objective()
    rgb = torch.rand(120, 3, dtype=torch.float64)
    xyz = torch.rand(120, 3, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    nbr = torch.randint(0, 120, (120, 8), generator=torch.Generator().manual_seed(6))
    feats = {"a": _feats(7), "b": _feats(8, 60, 4)}
    at_rest = obj(rgb, feats, nbr=nbr, xyz=xyz, rest=xyz, spacing=0.1, fold=lambda: torch.tensor(0.25))
    assert list(at_rest)[-2:] == ["offset_smooth", "fold"] and float(at_rest["offset_smooth"]) == 0.0
    assert float(at_rest["fold"]) == 0.25
    moved = xyz + 0.01 * torch.rand(120, 3, generator=torch.Generator().manual_seed(10), dtype=torch.float64)
    out = obj(rgb, feats, nbr=nbr, xyz=moved, rest=xyz, spacing=0.1)
    assert float(out["offset_smooth"]) == pytest.approx(10.0 * float(laplacian_sq((moved - xyz) / 0.1, nbr)))


def test_redraw_draws_new_slices_for_the_sliced_wasserstein_terms():
    obj, _, _ = _objective(network="local", style_loss="swd")
    rgb = torch.rand(120, 3, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    feats = {"a": _feats(7), "b": _feats(8, 60, 4)}
    before = {k: float(v) for k, v in obj(rgb, feats).items()}
    obj.redraw()
    after = {k: float(v) for k, v in obj(rgb, feats).items()}
    assert obj.round == 1 and after["style/a"] != before["style/a"] and after["palette"] != before["palette"]
    assert after["range"] == before["range"]


def test_gram_plus_swd_is_the_sum_of_both_normalised_terms():
    _style_term = style_term
    g = torch.Generator().manual_seed(0)
    target, x = torch.rand(300, 12, generator=g), torch.rand(200, 12, generator=g)
    cfg = StyleConfig()
    both = _style_term("gram+swd", target, cfg, 2, 200)(x)
    parts = _style_term("gram", target, cfg, 2, 200)(x) + _style_term("swd", target, cfg, 2, 200)(x)
    assert float(both) == pytest.approx(float(parts), rel=1e-6) and float(both) > 0


def test_nnfm_searches_a_seeded_subset_of_a_large_style(monkeypatch):
    """Beyond NNFM_STYLE_ROWS style rows the term matches against a seeded subset of them: the
    same subset for the same seed, another for another seed, every row of a smaller style."""
    from pointstyle.losses import nnfm_loss
    from pointstyle.transfer import objective

    monkeypatch.setattr(objective, "NNFM_STYLE_ROWS", 50)
    g = torch.Generator().manual_seed(0)
    target, x = torch.rand(400, 6, generator=g, dtype=torch.float64), torch.rand(80, 6, generator=g,
                                                                                 dtype=torch.float64)
    term = style_term("nnfm", target, StyleConfig(seed=3), 0, 80)
    rows = term.loss.style
    assert rows.shape == (50, 6)
    # the subset is rows of the (normalised) style, in order
    full = torch.nn.functional.normalize(target, dim=-1)
    hit = [int(torch.nonzero((full == r).all(1))[0]) for r in rows]
    assert hit == sorted(hit) and len(set(hit)) == 50
    assert float(term(x)) == pytest.approx(float(nnfm_loss(x, target[hit])), rel=1e-9)
    assert torch.equal(style_term("nnfm", target, StyleConfig(seed=3), 0, 80).loss.style, rows)
    assert not torch.equal(style_term("nnfm", target, StyleConfig(seed=4), 0, 80).loss.style, rows)
    assert style_term("nnfm", target[:40], StyleConfig(seed=3), 0, 80).loss.style.shape == (40, 6)
