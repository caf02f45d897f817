"""pointstyle.transfer.run: the run's stages, what it records, the threads it uses and gives back."""

from __future__ import annotations

import torch

from pointstyle import StyleConfig, methods
from pointstyle.data.pairs import pairs
from pointstyle.transfer import transfer
from pointsets import record_run_threads


def _pair(points: int = 3000):
    (_, content, style), = pairs(["blob-stripes"], points)
    return content, style


def test_the_run_records_its_stages_and_they_add_up():
    content, style = _pair()
    r = transfer(content, style, StyleConfig(steps=20, progress=False, pyramid=(4, 1), pyramid_steps=(0.5, 0.5)))
    stages = r.info["stages"]
    assert [s["points"] for s in stages] == sorted(s["points"] for s in stages)  # coarse to fine
    assert stages[-1]["points"] == r.info["working_points"] <= r.info["content_points"] == len(content)
    assert sum(s["steps_run"] for s in stages) == len(r.history) - 1  # one history, stage after stage
    assert sum(s["evaluations"] for s in stages) == r.info["evaluations"]
    assert sum(s["seconds"] for s in stages) == r.seconds
    assert r.stop_reason == stages[-1]["stop_reason"] and r.info["network"] == "vgg19"  # resolved for an image
    assert len(r.cloud) == len(content) and torch.equal(r.cloud.xyz, content.xyz)  # every point, unmoved
    assert set(r.losses) >= {"range", "palette"} | {f"style/{t}" for t in r.info["layers"]}


def test_the_registry_runs_the_same_as_transfer_itself():
    content, style = _pair(800)
    cfg = StyleConfig(steps=4, progress=False)
    a = transfer(content, style, cfg)
    b = methods.get("pointstyle").run(content, style, cfg)
    assert torch.equal(a.cloud.rgb, b.cloud.rgb) and a.history == b.history


def test_the_run_takes_its_threads_and_gives_them_back(monkeypatch):
    content, style = _pair(800)
    seen = record_run_threads(monkeypatch)
    before = torch.get_num_threads()
    transfer(content, style, StyleConfig(steps=2, progress=False, threads=2))
    transfer(content, style, StyleConfig(steps=2, progress=False))
    assert seen == [2, before] and torch.get_num_threads() == before


def test_the_final_style_loss_is_the_last_stages_and_only_its():
    """final_style_loss changes the last stage alone: the coarse stages run as before (same steps,
    same loss history up to the last stage), the last stage then matches nearest features, which
    its end state shows (the NNFM distance is lower than after the default's last stage)."""
    from pointstyle.transfer import objective

    content, style = _pair()
    cfg = StyleConfig(steps=24, progress=False, pyramid=(2, 1), pyramid_steps=(0.5, 0.5))
    base = transfer(content, style, cfg)
    assert len(base.info["stages"]) == 2
    nn = transfer(content, style, cfg.replace(final_style_loss="nnfm"))
    first = base.info["stages"][0]["steps_run"]
    assert nn.info["stages"][0]["steps_run"] == first and nn.history[:first + 1] == base.history[:first + 1]
    assert nn.info["final_style_loss"] == "nnfm" and base.info["final_style_loss"] is None
    assert not torch.equal(nn.cloud.rgb, base.cloud.rgb)
    # the last stage's terms are NNFM's: its end value is the cosine distance (at most 2 a tap), not Gram's
    taps = base.info["layers"]
    nnfm_end = sum(nn.losses[f"style/{t}"] / nn.info["layer_weights"][t] for t in taps if nn.info["layer_weights"][t])
    assert 0 < nnfm_end < 2 * len(taps)
    # and the NNFM distance of its result is lower than the default's, measured the same way
    def nnfm_of(result):
        from pointstyle.ops import geometry
        from pointstyle import networks
        from pointstyle.prepare import normalise_cloud, prepare_image_style

        sub, _, _ = normalise_cloud(result.cloud)
        net = networks.load("vgg19")
        h = geometry.point_spacing(sub.xyz.double().numpy())
        s, step = prepare_image_style(style, h, cfg.style_scale, cfg.max_style_points)
        s = s.to(dtype=torch.float32)
        fs = net(s.xyz, s.normals, s.rgb, net.prepare(s, spacing=step))
        fc = net(sub.xyz, sub.normals, sub.rgb, net.prepare(sub, spacing=step))
        return sum(float(objective.style_term("nnfm", fs[t], cfg)(fc[t])) for t in taps)
    assert nnfm_of(nn) < nnfm_of(base)
    one = cfg.replace(pyramid=(1,), pyramid_steps=(1.0,), steps=6)  # one stage: style_loss throughout
    assert torch.equal(transfer(content, style, one).cloud.rgb,
                       transfer(content, style, one.replace(final_style_loss="nnfm")).cloud.rgb)
