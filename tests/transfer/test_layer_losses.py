"""The Mazeika-Whitehead feature losses in pointstyle's own optimiser, per-layer weights, content losses."""

from __future__ import annotations

import pytest
import torch

import pointstyle as ps
from pointstyle.config import LOSSES, StyleConfig
from pointstyle.errors import ConfigError
from pointstyle.transfer import style_term


@pytest.fixture(scope="module")
def pair():
    from pointstyle.data.pairs import pairs

    (_, content, style), = pairs(["blob-stripes"], 400)
    return content, style


def test_new_losses_are_listed():
    assert {"chamfer", "hausdorff", "sum"} <= set(LOSSES)


@pytest.mark.parametrize("loss", ["chamfer", "hausdorff", "sum"])
def test_new_loss_falls_and_moves_colours(pair, loss):
    content, style = pair
    r = ps.stylize(content, style, steps=4, style_loss=loss, layers=["conv1", "conv3"], palette_weight=0.0, network="local",
                   progress=False)
    assert r.history[-1] < r.history[0]
    assert float((r.cloud.rgb - content.rgb).abs().max()) > 1e-3
    assert set(k for k in r.losses if k.startswith("style/")) == {"style/conv1", "style/conv3"}


def test_layer_weights_follow_the_formula(pair):
    """history[0] (before any step) with weights {a: 2, b: 0.5} is 2 L_a + 0.5 L_b, L_t the tap alone."""
    content, style = pair
    kw = dict(steps=1, style_loss="chamfer", palette_weight=0.0, style_weight=3.0, progress=False, network="local")
    alone = {t: ps.stylize(content, style, layers=[t], **kw).history[0] for t in ("conv1", "conv2")}
    mapped = ps.stylize(content, style, layers=["conv1", "conv2"], layer_weights={"conv1": 2.0, "conv2": 0.5},
                        **kw)
    listed = ps.stylize(content, style, layers=["conv1", "conv2"], layer_weights=[2.0, 0.5], **kw)
    expected = 2.0 * alone["conv1"] + 0.5 * alone["conv2"]
    assert mapped.history[0] == pytest.approx(expected, rel=1e-5)
    assert listed.history[0] == pytest.approx(expected, rel=1e-5)
    assert mapped.info["layer_weights"] == {"conv1": 2.0, "conv2": 0.5}
    # a tap the mapping does not name weighs 1
    partial = ps.stylize(content, style, layers=["conv1", "conv2"], layer_weights={"conv1": 2.0}, **kw)
    assert partial.history[0] == pytest.approx(2.0 * alone["conv1"] + alone["conv2"], rel=1e-5)


def test_losses_are_divided_by_the_style_scale():
    """Scaling a tap's features (result and style alike) leaves the normalised loss unchanged."""
    g = torch.Generator().manual_seed(0)
    f, s = torch.rand(50, 12, generator=g), torch.rand(70, 12, generator=g)
    cfg = StyleConfig(progress=False)
    for kind in ("chamfer", "hausdorff", "sum"):
        a = float(style_term(kind, s, cfg, 0, len(f))(f))
        b = float(style_term(kind, 10.0 * s, cfg, 0, len(f))(10.0 * f))
        assert b == pytest.approx(a, rel=1e-5), kind
    # chamfer against itself is 0; "sum" resamples the style to the result's rows
    assert float(style_term("chamfer", s, cfg)(s)) == pytest.approx(0.0, abs=1e-7)
    assert style_term("sum", s, cfg, 0, 50).loss.target.shape == (50, 12)
    assert style_term("sum", s, cfg, 0, 90).loss.target.shape == (90, 12)


@pytest.mark.parametrize("kind", ["chamfer", "hausdorff"])
def test_content_loss_options(pair, kind):
    content, style = pair
    r = ps.stylize(content, style, steps=2, content_loss=kind, content_weight=1.0, progress=False)
    assert r.losses["content"] > 0  # the colours moved off the content's: its features did too
    mse = ps.stylize(content, style, steps=2, content_weight=1.0, progress=False)
    none = ps.stylize(content, style, steps=2, progress=False)
    assert "content" not in none.losses and mse.losses["content"] != r.losses["content"]
    assert r.config.content_loss == kind and r.info["content_layer"] == mse.info["content_layer"]


@pytest.mark.parametrize("kw, words", [
    (dict(layer_weights=[1.0, 2.0]), ["layer_weights", "needs layers"]),
    (dict(layers=["conv1"], layer_weights=[1.0, 2.0]), ["layer_weights", "2 weight"]),
    (dict(layers=["conv1"], layer_weights={"conv2": 1.0}), ["layer_weights", "conv2"]),
    (dict(layer_weights={"conv1": -1.0}), ["layer_weights['conv1']", "non-negative"]),
    (dict(layer_weights={"conv1": True}), ["layer_weights['conv1']"]),
    (dict(layers=["conv1"], layer_weights=[float("nan")]), ["layer_weights[0]"]),
    (dict(layer_weights="conv1"), ["layer_weights"]),
    (dict(layer_weights={}), ["layer_weights"]),
    (dict(style_loss="chamfers"), ["style_loss", "chamfer"]),
    (dict(content_loss="l1"), ["content_loss", "mse"]),
])
def test_bad_layer_weights_name_the_field(kw, words):
    with pytest.raises(ConfigError) as e:
        StyleConfig(**kw)
    for w in words:
        assert w in str(e.value)


def test_layer_weights_round_trip_and_unmatched_tap(pair):
    cfg = StyleConfig(layers=["conv1", "conv2"], layer_weights=[1.0, 0.25])
    assert StyleConfig.from_dict(cfg.to_dict()) == cfg
    cfg = StyleConfig(layer_weights={"conv9": 1.0})  # checked against the network's taps when run
    content, style = pair
    with pytest.raises(ConfigError, match="layer_weights"):
        ps.stylize(content, style, cfg.replace(steps=1, progress=False))
