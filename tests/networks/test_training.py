"""networks.data / train / evaluate and the trained-weights registry: procedural data,
a tiny training run, loading with hash checks, probes and the ``networks`` CLI.

Everything is tiny (a few hundred points, a few dozen steps) and runs on one thread.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import time

import numpy as np
import pytest
import torch

from pointstyle import networks, stylize
from pointstyle.errors import ConfigError, FileFormatError, InputFileNotFoundError, OutputExistsError
from pointstyle.apps.cli import main
from pointstyle.networks import data as D
from pointstyle.networks.evaluate import evaluate
from pointstyle.networks.train import MAX_BYTES, train

TINY = dict(points_range=(200, 300), heldout=7, pool=4, batch=2, refresh_every=0, eval_every=10, progress=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A two-layer LocalNet trained for 30 steps on a fixed pool of 4 samples."""
    out = tmp_path_factory.mktemp("weights")
    result = train("local", minutes=1.0, max_steps=30, seed=0, out_dir=out, recolour=False, lr=1e-2,
                   channels=(8, 16), **TINY)
    return out, result


@pytest.fixture()
def no_shipped_weights(monkeypatch, tmp_path):
    """Point the package's weights folder at an empty folder."""
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setattr(networks, "_shipped_weights", lambda: empty)
    return empty


def _same_cloud(a, b) -> bool:
    return all(torch.equal(x, y) for x, y in zip((a.xyz, a.normals, a.rgb), (b.xyz, b.normals, b.rgb)))


# ---------------------------------------------------------------------------- data
def test_data_is_deterministic_per_seed():
    a = D.make_dataset(7, seed=3, points_range=(200, 400))
    b = D.make_dataset(7, seed=3, points_range=(200, 400))
    c = D.make_dataset(7, seed=4, points_range=(200, 400))
    for (ca, la), (cb, lb) in zip(a, b):
        assert la == lb and _same_cloud(ca, cb)
    assert any(len(ca) != len(cc) or not _same_cloud(ca, cc) for (ca, _), (cc, _) in zip(a, c))
    # sample i depends on (seed, i) only, not on the dataset size
    assert _same_cloud(D.make_dataset(2, seed=3, points_range=(200, 400))[1][0], a[1][0])
    s1, l1 = D.make_sample(11, points_range=(300, 300))
    s2, l2 = D.make_sample(np.random.default_rng(11), points_range=(300, 300))
    assert l1 == l2 and _same_cloud(s1, s2)


def test_labels_in_range_and_every_family_occurs():
    classes = D.n_classes()
    assert classes == {"texture": len(D.TEXTURES), "scale": len(D.SCALE_EDGES) - 1, "shape": len(D.SHAPES)}
    samples = D.make_dataset(14, seed=0, points_range=(150, 250))
    samples += D.make_dataset(28, seed=1, points_range=(150, 250), balanced=False)
    for cloud, lab in samples:
        for task, n in classes.items():
            assert isinstance(lab[task], int) and 0 <= lab[task] < n, (task, lab)
        assert 150 <= len(cloud) == lab["points"] <= 250
        assert cloud.xyz.dtype == torch.float32
        assert float(cloud.rgb.min()) >= 0 and float(cloud.rgb.max()) <= 1
        torch.testing.assert_close(cloud.normals.norm(dim=1), torch.ones(len(cloud)), atol=1e-5, rtol=0)
        diag = float((cloud.xyz.max(0).values - cloud.xyz.min(0).values).norm())
        assert 0.6 < diag < 1.1  # the mesh has unit diagonal; a sparse sample may miss its tips
    assert {lab["texture"] for _, lab in samples[:14]} == set(range(len(D.TEXTURES)))


def test_every_texture_and_shape_can_be_forced():
    rng = np.random.default_rng(0)
    for s in range(len(D.SHAPES)):
        cloud, lab, unit = D.make_shape(rng, (400, 400), shape=s)
        assert lab["shape"] == s and len(cloud) == 400 and unit > 0
        for t in range(len(D.TEXTURES)):
            b = s % 4
            rgb, tex = D.make_texture(rng, cloud.xyz, unit, texture=t, scale=b)
            assert tex == {"texture": t, "scale": b}
            assert rgb.shape == (400, 3) and np.isfinite(rgb).all()
            # not a flat colour (the largest bins may exceed a sparse shape: one big dot covers
            # it, or it sees a smooth patch of a photograph)
            if b < (2 if D.TEXTURES[t] == "image" else 3):
                assert rgb.std(0).max() > 0.01, (s, t)
    with pytest.raises(ConfigError, match="points_range"):
        D.make_shape(rng, (10, 5))


def test_sample_generation_is_fast():
    D.make_sample(0, points_range=(2000, 2000))  # builds the cached primitives and images
    times = []
    for i in range(5):
        t = time.perf_counter()
        D.make_sample(i, points_range=(2000, 2000))
        times.append(time.perf_counter() - t)
    assert np.median(times) < 0.25, times  # about 0.005 s on an idle core; generous for a shared machine


# ---------------------------------------------------------------------------- textures are what they claim
def _frame(seed=0):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    across = np.cross(d, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    return d, across, np.cross(d, across)


def test_stripes_change_along_their_direction_not_across():
    d, u, v = _frame(0)
    pal = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    period = 0.2
    t = np.linspace(0, 1, 401)
    along = D.stripes(t[:, None] * d + 0.013, d, period, pal)
    grid = np.random.default_rng(1).uniform(-2, 2, (400, 2))
    across = D.stripes(0.05 * d + grid[:, :1] * u + grid[:, 1:] * v, d, period, pal)
    assert (np.abs(np.diff(across, axis=0)).sum() == 0)  # constant on a plane x . d = const
    changes = int((np.abs(np.diff(along, axis=0)).sum(1) > 0).sum())
    assert changes == pytest.approx(2 * 1 / period, abs=1)  # two colour changes per period
    # three colours: bands in order
    pal3 = np.eye(3)
    bands = D.stripes(np.array([0.1, 0.5, 0.9])[:, None] * d, d, 1.0, pal3)
    np.testing.assert_array_equal(bands, pal3)


def test_checkers_dots_voronoi_gradient_noise_image():
    pal = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    # checkers: half a period along a lattice axis flips the colour, a whole period keeps it
    rot = np.eye(3)
    p = np.array([[0.05, 0.05, 0.05]])
    c0 = D.checkers(p, rot, 0.2, pal)
    np.testing.assert_array_equal(D.checkers(p + [0.1, 0, 0], rot, 0.2, pal), 1 - c0)
    np.testing.assert_array_equal(D.checkers(p + [0, 0.2, 0], rot, 0.2, pal), c0)
    # dots: dot colour within the radius of a centre, background elsewhere
    centres = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    out = D.dots(np.array([[0.05, 0, 0], [0.5, 0, 0], [1.0, 0.09, 0]]), centres, 0.1, [1, 1, 1],
                 np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    np.testing.assert_array_equal(out, [[1, 0, 0], [1, 1, 1], [0, 1, 0]])
    # voronoi: each point takes its nearest seed's colour; borders where two seeds are equally near
    seeds = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    cols = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    out = D.voronoi(np.array([[0.2, 0, 0], [0.8, 0.3, 0], [0.5, 0.4, 0]]), seeds, cols, border=0.05)
    np.testing.assert_array_equal(out, [[1, 0, 0], [0, 0, 1], [0, 0, 0]])
    # linear gradient: first colour at the origin, last one a length further, mean halfway; flat across
    d, u, _ = _frame(2)
    pts = np.array([0.0, 0.5, 1.0])[:, None] * d * 0.3
    g = D.gradient(pts, [0, 0, 0], 0.3, pal, direction=d)
    np.testing.assert_allclose(g, [[1, 1, 1], [0.5, 0.5, 0.5], [0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(D.gradient(pts + 0.7 * u, [0, 0, 0], 0.3, pal, direction=d), g, atol=1e-12)
    # band-limited noise: smooth well below its wavelength, varied at it
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(16, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    x = rng.uniform(-1, 1, (500, 3))
    f = np.full(16, 1 / 0.2)
    ph = rng.uniform(0, 2 * np.pi, 16)
    base = D.noise(x, dirs, f, ph, pal)
    near = D.noise(x + 0.002 * d, dirs, f, ph, pal)
    far = D.noise(x + 0.1 * d, dirs, f, ph, pal)
    assert np.abs(base - near).mean() < 0.1 * np.abs(base - far).mean()
    # image: constant along the projection axis, and the image corner at the origin
    img = np.random.default_rng(4).uniform(size=(8, 8, 3))
    axis = np.array([0.0, 0.0, 1.0])
    q = np.random.default_rng(5).uniform(-1, 1, (50, 3))
    a = D.image_projection(q, img, axis, 1.0)
    np.testing.assert_allclose(D.image_projection(q + [0, 0, 0.7], img, axis, 1.0), a, atol=1e-12)
    np.testing.assert_allclose(D.image_projection(np.zeros((1, 3)), img, axis, 1.0)[0], img[0, 0], atol=1e-12)


# ---------------------------------------------------------------------------- training
def test_training_lowers_the_loss_and_writes_weights_and_card(trained):
    out, result = trained
    steps = [r for r in result.log if not r.get("final")]
    assert len(steps) == 30 and result.log[-1]["final"]
    losses = [r["loss"] for r in steps]
    assert np.mean(losses[-5:]) < 0.5 * np.mean(losses[:5]), losses
    for r in steps:
        assert math.isclose(r["loss"], sum(r[f"loss_{t}"] for t in D.TASKS), rel_tol=1e-9)
    assert "heldout" in steps[9] and "heldout" not in steps[8]  # eval_every=10
    for p in (result.weights_path, result.heads_path, result.card_path, result.log_path):
        assert p.is_file() and p.parent == out
    lines = [json.loads(x) for x in result.log_path.read_text().splitlines()]
    assert lines == json.loads(json.dumps(result.log))
    card = json.loads(result.card_path.read_text())
    assert card == json.loads(json.dumps(result.card))
    blob = result.weights_path.read_bytes()
    assert card["sha256"] == hashlib.sha256(blob).hexdigest() and card["bytes"] == len(blob) <= MAX_BYTES
    assert card["heads_sha256"] == hashlib.sha256(result.heads_path.read_bytes()).hexdigest()
    assert card["architecture"] == {"name": "local", "class": "LocalNet",
                                    "kwargs": {"channels": [8, 16], "k": 16, "sigma": 0.8, "rings": 2,
                                               "activation": "silu"}}
    assert card["parameters"] == sum(p.numel() for p in result.net.parameters())
    flops = card["flops_per_point"]
    assert list(flops["per_tap"]) == ["conv1", "conv2"]
    assert flops["level_fraction"]["conv1"] == 1.0 and 0 < flops["level_fraction"]["conv2"] < 1
    assert flops["per_tap"]["conv1"] == 13 * 3 * 8 + 16 * 13 * 3  # kernel mixing + hat sampling, every point
    assert flops["cumulative"]["conv2"] == pytest.approx(sum(flops["per_tap"].values()))
    assert card["training"]["steps"] == 30 and card["training"]["stop_reason"] == "max_steps"
    assert card["data"]["train_seed"] == 0 and card["data"]["heldout_seed"] != 0
    assert card["torch"] == torch.__version__ and card["date"]
    for acc in card["heldout_accuracy"].values():
        assert 0 <= acc <= 1
    # the state saved is the trained one
    state = torch.load(result.weights_path, weights_only=True)
    for k, v in result.net.state_dict().items():
        assert torch.equal(state[k], v), k


def test_training_refuses_overwrite_and_bad_settings(trained, tmp_path):
    out, _ = trained
    with pytest.raises(OutputExistsError, match="local.pt"):
        train("local", max_steps=1, out_dir=out, channels=(4,), **TINY)
    with pytest.raises(ConfigError, match="to train"):
        train("patch", max_steps=1, out_dir=tmp_path, **TINY)
    with pytest.raises(ConfigError, match="MB"):
        train("local", max_steps=1, out_dir=tmp_path, channels=(512, 512, 512), **TINY)
    with pytest.raises(ConfigError, match="minutes"):
        train("local", minutes=0, out_dir=tmp_path, **TINY)
    with pytest.raises(ConfigError, match="heads_on"):
        train("local", max_steps=1, out_dir=tmp_path, heads_on=["conv9"], channels=(4,), **TINY)


def test_minutes_budget_stops_training(tmp_path):
    result = train("local", minutes=0.02, out_dir=tmp_path, channels=(4, 4), **TINY)
    assert result.card["training"]["stop_reason"] == "minutes"
    assert result.card["training"]["steps"] >= 1
    assert result.card["training"]["minutes"] < 0.2


def test_pointnet_trains_and_loads(tmp_path, sphere):
    result = train("pointnet-mw", max_steps=3, out_dir=tmp_path, channels=(8, 8, 16), **TINY)
    assert result.card["head"]["taps"] == ["conv2", "conv3"]
    assert result.card["flops_per_point"]["per_tap"] == {"conv1": 72.0, "conv2": 64.0, "conv3": 128.0}
    net = networks.load("pointnet-mw", weights="trained", weights_dir=tmp_path)
    assert net.init == "trained" and net.channels == (8, 8, 16)
    out = net(sphere.xyz, sphere.normals, sphere.rgb)
    ref = result.net(sphere.xyz, sphere.normals, sphere.rgb)
    torch.testing.assert_close(out["conv3"], ref["conv3"])


# ---------------------------------------------------------------------------- loading
def test_load_trained_weights(trained, sphere):
    out, result = trained
    net = networks.load("local", weights="trained", weights_dir=out)
    assert net.init == "trained" and not net.training
    assert all(not p.requires_grad for p in net.parameters())
    assert net.channels == (8, 16)
    for k, v in result.net.state_dict().items():
        assert torch.equal(net.state_dict()[k], v), k
    random = networks.load("local", weights="random", seed=0, channels=(8, 16))
    nb = net.prepare(sphere)
    got = net(sphere.xyz, sphere.normals, sphere.rgb, nb)
    ref = result.net(sphere.xyz, sphere.normals, sphere.rgb, nb)
    rnd = random(sphere.xyz, sphere.normals, sphere.rgb, nb)
    for t in net.taps:
        torch.testing.assert_close(got[t], ref[t])
        assert not torch.allclose(got[t], rnd[t], atol=1e-3), t
    # architecture arguments must agree with the card
    assert networks.load("local", weights="trained", weights_dir=out, channels=(8, 16)).channels == (8, 16)
    with pytest.raises(ConfigError, match="channels"):
        networks.load("local", weights="trained", weights_dir=out, channels=(8, 32))


def test_corrupt_and_missing_weights_name_the_file(trained, tmp_path):
    src, _ = trained
    bad = tmp_path / "bad"
    shutil.copytree(src, bad)
    blob = bytearray((bad / "local.pt").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (bad / "local.pt").write_bytes(bytes(blob))
    with pytest.raises(FileFormatError, match=r"local\.pt: corrupt trained weights for 'local'.*sha256"):
        networks.load("local", weights="trained", weights_dir=bad)
    (bad / "local.pt").unlink()
    with pytest.raises(InputFileNotFoundError, match=r"no trained weights shipped for 'local' .*local\.pt.*"
                                         r"`pointstyle networks train local`"):
        networks.load("local", weights="trained", weights_dir=bad)
    shutil.copy(src / "local.pt", bad / "local.pt")
    (bad / "local.json").unlink()
    with pytest.raises(InputFileNotFoundError, match=r"local\.json"):
        networks.load("local", weights="trained", weights_dir=bad)
    with pytest.raises(InputFileNotFoundError, match="no trained weights shipped for 'pointnet-mw'"):
        networks.load("pointnet-mw", weights="trained", weights_dir=src)
    with pytest.raises(ConfigError, match="network 'patch' cannot have weights='trained'"):
        networks.load("patch", weights="trained", weights_dir=src)


def test_shipped_weights_are_read_through_importlib_resources(trained, monkeypatch, sphere, style_image):
    """stylize(weights="trained") reads the package's weights folder; point it at the trained one."""
    out, _ = trained
    monkeypatch.setattr(networks, "_shipped_weights", lambda: out)
    result = stylize(sphere, style_image, steps=1, progress=False, network="local", weights="trained")
    assert result.info["network_init"] == "trained"


def test_stylize_reads_weights_dir(trained, sphere, style_image, tmp_path):
    """stylize(weights_dir=) loads a user's own training run; its sha256 is recorded."""
    out, _ = trained
    result = stylize(sphere, style_image, steps=1, progress=False, network="local", weights_dir=str(out))
    assert result.info["network"] == "local" and result.info["network_init"] == "trained"
    assert result.info["weights_sha256"] == networks.card("local", weights_dir=out)["sha256"]
    assert result.info["network_config"]["channels"] == list(networks.card("local", weights_dir=out)
                                                            ["architecture"]["kwargs"]["channels"])
    with pytest.raises(ConfigError, match="weights_dir"):
        stylize(sphere, style_image, steps=1, progress=False, weights_dir=str(tmp_path / "nowhere"))
    with pytest.raises(InputFileNotFoundError, match="no trained weights shipped for 'pointnet-mw'"):
        stylize(sphere, style_image, steps=1, progress=False, network="pointnet-mw", weights_dir=str(out))


def test_missing_shipped_weights(no_shipped_weights):
    with pytest.raises(InputFileNotFoundError, match=r"no trained weights shipped for 'local'.*local\.pt"):
        networks.load("local", weights="trained")


# ---------------------------------------------------------------------------- evaluation
def test_evaluate_trained_and_random(trained):
    out, _ = trained
    res = evaluate("local", "trained", weights_dir=out, samples=14)
    assert res["init"] == "trained" and res["points_range"] == [200, 300]
    assert list(res["probe"]) == ["conv1", "conv2"]
    for group in ("probe", "head_probe", "heads"):
        for v in res[group].values():
            assert 0.0 <= v <= 1.0
    assert res["train"] + res["test"] == 14
    rnd = evaluate("local", "random", samples=14, points_range=(200, 300), channels=(4, 4, 4))
    assert rnd["heads"] is None and rnd["init"] == "random" and list(rnd["probe"]) == ["conv1", "conv2", "conv3"]
    assert all(0.0 <= v <= 1.0 for v in rnd["probe"].values())
    with pytest.raises(ConfigError, match="was used to train"):
        evaluate("local", "trained", weights_dir=out, samples=14, seed=0)
    with pytest.raises(ConfigError, match="samples"):
        evaluate("local", "random", samples=2)


# ---------------------------------------------------------------------------- CLI
def test_cli_networks_train_and_eval(tmp_path, capsys):
    out = tmp_path / "w"
    args = ["networks", "train", "local", "--minutes", "0.05", "--max-steps", "2", "--out", str(out),
            "--points", "200,300", "--heldout", "7", "--pool", "2", "--channels", "4,8", "--quiet"]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == ["local.heads.pt", "local.json", "local.log.jsonl", "local.pt"]
    assert "local.pt" in capsys.readouterr().out
    assert main(args) == 2
    assert "exists already" in capsys.readouterr().err
    report = tmp_path / "eval.json"
    assert main(["networks", "eval", "local", "--weights-dir", str(out), "--samples", "8", "--quiet",
                 "--json", str(report)]) == 0
    printed = capsys.readouterr().out
    assert "texture linear probe per tap" in printed and "trained heads" in printed
    assert set(json.loads(report.read_text())["probe"]) == {"conv1", "conv2"}
    assert main(["networks", "eval", "local", "--weights-dir", str(tmp_path / "none"), "--samples", "8",
                 "--quiet"]) == 2
    assert "local.pt not found" in capsys.readouterr().err
    assert main(["networks", "eval", "local", "--random-weights", "--samples", "8", "--points", "200,300",
                 "--channels", "4", "--quiet"]) == 0
    assert "random weights" in capsys.readouterr().out
    assert main(["networks", "train", "local", "--points", "200", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "--points" in capsys.readouterr().err
