"""pointstyle.config: StyleConfig is checked on construction, frozen, documented per field, and round-trips;
StyleResult's record is JSON."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json

import pytest
import torch

from pointstyle import PointCloud, StyleConfig, StyleResult
from pointstyle.config import LOSSES
from pointstyle.errors import ConfigError, UnknownSettingError


def test_every_field_is_documented_where_it_is_declared():
    """Each field of StyleConfig is followed by its docstring (the help texts and the README point there)."""
    tree = ast.parse(inspect.getsource(StyleConfig))
    body = tree.body[0].body
    documented = {body[i].target.id for i in range(len(body) - 1) if isinstance(body[i], ast.AnnAssign)
                  and isinstance(body[i + 1], ast.Expr) and isinstance(body[i + 1].value, ast.Constant)
                  and isinstance(body[i + 1].value.value, str) and len(body[i + 1].value.value) > 20}
    assert {f.name for f in dataclasses.fields(StyleConfig)} == documented


def test_frozen_and_replace_checks_like_a_new_config():
    cfg = StyleConfig(steps=10)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 20  # type: ignore[misc]
    new = cfg.replace(steps=20, layers=["relu1_1"])
    assert (new.steps, new.layers, cfg.steps) == (20, ("relu1_1",), 10)  # a list becomes a tuple
    with pytest.raises(ConfigError, match="steps must be an integer >= 1, got 0"):
        cfg.replace(steps=0)
    with pytest.raises(UnknownSettingError, match=r"StyleConfig has no field\(s\) \['stepz'\]"):
        cfg.replace(stepz=3)


def test_to_dict_and_from_dict_round_trip_through_json():
    cfg = StyleConfig(steps=7, layers=["conv1", "conv2"], layer_weights=[1.0, 0.5], pyramid=(4, 1),
                      pyramid_steps=(0.5, 0.5), direction=(0.0, 1.0, 0.0), network="local", weights="random",
                      colour_levels=(0, 2))
    d = json.loads(json.dumps(cfg.to_dict()))
    assert d["layers"] == ["conv1", "conv2"] and d["pyramid"] == [4, 1]  # tuples written as lists
    assert StyleConfig.from_dict(d) == cfg
    with pytest.raises(UnknownSettingError, match="nope"):
        StyleConfig.from_dict({**d, "nope": 1})


@pytest.mark.parametrize("kw, words", [
    (dict(pyramid=(4, 2)), "pyramid must be decreasing integers >= 1 ending in 1"),
    (dict(pyramid=(1, 4)), "pyramid must be decreasing"),
    (dict(pyramid_steps=(1.0,)), "pyramid_steps must hold 3 positive number"),
    (dict(layers="relu1_1"), "layers must be a list of tap names, got the string 'relu1_1'"),
    (dict(direction="w"), "direction"),
    (dict(device="tpu"), "device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got 'tpu'"),
    (dict(threads=0), "threads must be an integer >= 1 or None, got 0"),
    (dict(detail_sample="yes"), "detail_sample must be True or False"),
    (dict(remove_outliers=1), "remove_outliers must be True or False, got 1"),
    (dict(mesh_colours="uv"), "mesh_colours must be one of 'vertex', 'texture'; got 'uv'"),
    (dict(network_options=[4, 8]), "network_options must be a dict"),
    (dict(weights_dir="/nonexistent/folder"), "weights_dir: '/nonexistent/folder' is not a folder"),
    (dict(seed=-1), "seed must be an integer >= 0, got -1"),
    (dict(content_loss="l2"), "content_loss must be one of 'mse', 'chamfer', 'hausdorff'; got 'l2'"),
])
def test_a_bad_value_is_a_config_error_naming_the_field(kw, words):
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        StyleConfig(**kw)


def test_defaults_resolve_by_the_style_and_the_offsets():
    cfg = StyleConfig()
    assert cfg.network is None
    assert cfg.resolved_network(image_style=True) == "vgg19" and cfg.resolved_network(image_style=False) == "local"
    assert StyleConfig(offsets=True).network == "patch"  # vgg19 reads colours only
    assert StyleConfig(network="vgg19").resolved_style_loss() == "gram"
    assert StyleConfig(network="local").resolved_style_loss() == "swd"
    assert StyleConfig(style_loss="nnfm").resolved_style_loss() == "nnfm"
    assert set(LOSSES) == {"gram", "swd", "gram+swd", "nnfm", "chamfer", "hausdorff", "sum"}
    assert StyleConfig(device="cpu").resolved_device() == torch.device("cpu")


def test_tap_weights_from_a_mapping_or_a_list():
    assert StyleConfig().tap_weights(["a", "b"]) == {"a": 1.0, "b": 1.0}
    assert StyleConfig(layer_weights={"b": 0.5}).tap_weights(["a", "b"]) == {"a": 1.0, "b": 0.5}
    assert StyleConfig(layers=["a", "b"], layer_weights=[2, 3]).tap_weights(["a", "b"]) == {"a": 2.0, "b": 3.0}
    with pytest.raises(ConfigError, match=r"layer_weights names \['c'\], not among the matched taps"):
        StyleConfig(layer_weights={"c": 1.0}).tap_weights(["a", "b"])


def test_a_results_summary_is_json_without_the_cloud_mesh_or_extras():
    cloud = PointCloud.create(torch.eye(3), torch.eye(3), torch.full((3, 3), 0.5))
    r = StyleResult(cloud, [3.0, 2.0, 1.5], StyleConfig(steps=2), 1.25, 0.5, "steps", {"style/a": 1.5},
                    {"network": "vgg19"}, extras={"image": torch.zeros(2, 2)})
    s = json.loads(json.dumps(r.summary()))
    assert s == {"method": "pointstyle", "steps": 3, "seconds": 1.25, "setup_seconds": 0.5, "stop_reason": "steps",
                 "final_loss": 1.5, "losses": {"style/a": 1.5}, "history": [3.0, 2.0, 1.5],
                 "config": StyleConfig(steps=2).to_dict(), "info": {"network": "vgg19"}}
    assert r.steps == 3
    assert StyleResult(cloud, [], {}, 0.0, 0.0, "closed-form").summary()["final_loss"] is None


def test_weights_default_per_network():
    assert StyleConfig(network="patch").resolved_weights() == "none"  # nothing to learn
    assert StyleConfig(network="pointnet-mw").resolved_weights() == "trained"
    assert StyleConfig().resolved_weights(image_style=True) == "pretrained"  # vgg19 for an image style
    assert StyleConfig().resolved_weights(image_style=False) == "trained"  # local for a cloud style
    assert StyleConfig(weights="random").resolved_weights() == "random"
    with pytest.raises(ConfigError, match="weights must be one of None, 'pretrained', 'trained', 'random', 'none'"):
        StyleConfig(weights="imagenet")
    for network, weights in (("vgg19", "trained"), ("patch", "random"), ("local", "pretrained"),
                             ("pointnet-mw", "none")):
        with pytest.raises(ConfigError, match=rf"network '{network}' cannot have weights='{weights}'"):
            StyleConfig(network=network, weights=weights)


@pytest.mark.parametrize("bad", ["w", "xy", [1, 0], [0, 0, 0], [float("nan"), 0, 1]])
def test_bad_direction_names_the_field(bad):
    with pytest.raises(ConfigError, match="direction"):
        StyleConfig(direction=bad)
