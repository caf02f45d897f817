"""Reconstruction from photos, checked against the known surfaces of the library's own synthetic captures."""

from __future__ import annotations

import numpy as np
import pytest

from pointstyle.capture import read_capture
from pointstyle.errors import ConfigError, InputError, UnknownSettingError
from pointstyle.reconstruct import ReconstructConfig, reconstruct
from pointstyle.reconstruct.evaluate import psnr, surface_scores, view_scores
from pointstyle.reconstruct.hull import hull_field, hull_mesh, mask_distance
from pointstyle.reconstruct.stereo import grey, neighbours, plane_hypotheses, sweep
from pointstyle.reconstruct.synthetic import make_scene, synthetic_capture
from pointstyle.reconstruct.views import MeshScene

SMALL = dict(resolution=128, hull_resolution=64, planes=32, refine=8)


@pytest.fixture(scope="module")
def facade(tmp_path_factory):
    root, scene, cams = synthetic_capture(tmp_path_factory.mktemp("rec") / "facade", "facade", views=12,
                                          width=192, height=112, resolution=0.03)
    cap = read_capture(root)
    train, test = cap.split(4)
    rec = reconstruct(cap, views=train, image_size=192, **SMALL)
    return cap, scene, train, test, rec


@pytest.fixture(scope="module")
def blob(tmp_path_factory):
    root, scene, cams = synthetic_capture(tmp_path_factory.mktemp("rec") / "object", "object", views=16,
                                          width=112, height=112, resolution=0.03)
    cap = read_capture(root)
    train, test = cap.split(4)
    rec = reconstruct(cap, views=train, image_size=112, **SMALL)
    return cap, scene, train, test, rec


def test_hull_holds_the_object_and_fits_the_masks(blob):
    cap, scene, train, _, _ = blob
    cams = [cap.unit_cameras()[i] for i in train]
    masks = [cap.mask(i) for i in train]
    v, f, step = hull_mesh(cams, masks, 96)
    # every true surface point is inside the hull (up to its grid)
    inside = hull_field(scene.vertices[::7], cams, [mask_distance(m) for m in masks])
    assert inside.min() > -1.5 * step
    # and the hull's silhouettes are the masks
    hs = MeshScene(v, f)
    ious = [(m & hs.cast(c).mask).sum() / (m | hs.cast(c).mask).sum() for c, m in zip(cams, masks)]
    assert min(ious) > 0.9


def test_plane_sweep_finds_the_true_depth(facade):
    cap, scene, train, _, _ = facade
    cams = cap.unit_cameras()
    i = train[2]
    nb = neighbours(cams, 4)[i]
    truth = MeshScene(scene.vertices, scene.faces).cast(cams[i]).depth
    m = cap.mask(i)
    near, far = np.where(m, 1.0, np.nan), np.where(m, 2.4, np.nan)
    r = sweep(grey(cap.image(i)), m, cams[i], [(grey(cap.image(j)), cap.mask(j), cams[j]) for j in nb],
              plane_hypotheses(near, far, 48))
    ok = np.isfinite(r.depth) & np.isfinite(truth)
    assert ok.sum() > 0.5 * m.sum()
    err = np.abs(r.depth[ok] - truth[ok])
    assert np.median(err) < 0.01  # a plane step is about 0.025 here: the parabola refines it


def test_facade_reconstruction_finds_what_the_hull_cannot(facade):
    """Seen from an arc in front, the hull is a wedge; photo-consistency finds the wall and its recessed windows."""
    cap, scene, train, _, rec = facade
    cams = [cap.unit_cameras()[i] for i in train]
    s = surface_scores(rec.unit_vertices(), rec.faces, scene.vertices, scene.faces, cams, samples=40000)
    hv, hf, _ = hull_mesh(cams, [cap.mask(i) for i in train], 128)
    h = surface_scores(hv, hf, scene.vertices, scene.faces, cams, samples=40000)
    assert s["chamfer"] < 0.03 and s["chamfer"] < 0.25 * h["chamfer"]
    assert s["normal_consistency"] > 0.75
    # the windows are recessed 0.04 behind the wall: the reconstruction's depth there is behind the wall's
    from pointstyle.reconstruct.synthetic import _FRONT_Z, _in_window

    cam = cams[len(cams) // 2]
    got = MeshScene(rec.unit_vertices(), rec.faces).cast(cam).depth
    truth = MeshScene(scene.vertices, scene.faces).cast(cam)
    pix = np.argwhere(truth.mask)  # (row, column)
    rays = cam.rays(pix[:, ::-1].astype(float))
    X = cam.centre + rays * (truth.depth[truth.mask] / (rays @ cam.forward))[:, None]
    wall = np.abs(X[:, 2] - _FRONT_Z) < 0.005
    window = (X[:, 2] > _FRONT_Z + 0.03) & _in_window(X[:, 0], X[:, 1])
    d = got[pix[:, 0], pix[:, 1]]
    ok = np.isfinite(d)
    assert window.sum() > 50 and wall.sum() > 500
    assert np.median(d[window & ok]) - np.median(d[wall & ok]) > 0.02


def test_object_seen_from_all_round_is_close_to_the_truth(blob):
    cap, scene, train, _, rec = blob
    cams = [cap.unit_cameras()[i] for i in train]
    s = surface_scores(rec.unit_vertices(), rec.faces, scene.vertices, scene.faces, cams, samples=40000)
    assert s["chamfer"] < 0.012 and s["normal_consistency"] > 0.85
    assert s["seen_fraction"] > 0.9


def test_colours_and_silhouettes_in_held_out_views(facade):
    cap, _, _, test, rec = facade
    scores = view_scores(rec, cap, test)
    assert min(x["iou"] for x in scores) > 0.8
    assert min(x["psnr"] for x in scores) > 15.0
    # registered: against the photo of the next held-out view instead, the same renders score far worse
    others = [cap.image(test[(k + 1) % len(test)]) for k in range(len(test))]
    worse = view_scores(rec, cap, test, truth=others)
    assert np.mean([x["psnr"] for x in worse]) < np.mean([x["psnr"] for x in scores]) - 2


def test_reconstruction_is_in_world_coordinates_with_normals_towards_the_cameras(facade):
    cap, _, train, _, rec = facade
    xyz = rec.cloud.xyz.double().numpy()
    n = rec.cloud.normals.double().numpy()
    centres = np.stack([cap.cameras[i].centre for i in train])
    to_cam = centres.mean(0) - xyz
    assert ((n * to_cam).sum(1) > 0).mean() > 0.8
    # world = the unit frame scaled by 8 (the capture's scale_mat)
    assert 5.0 < np.linalg.norm(xyz.max(0) - xyz.min(0)) < 16.0
    assert rec.info["seconds"]["total"] > 0 and rec.info["points"] == len(rec.cloud)
    assert set(rec.info["seconds"]) >= {"hull", "stereo coarse", "stereo fine", "fuse", "colour"}


def test_psnr_known_answer():
    a = np.zeros((4, 4, 3))
    b = np.full((4, 4, 3), 0.1)
    assert psnr(a, b, np.ones((4, 4), bool)) == pytest.approx(20.0)


def test_settings_are_checked():
    with pytest.raises(ConfigError, match="resolution must be an integer from 32 to 2048, got 0"):
        ReconstructConfig(resolution=0)
    with pytest.raises(ConfigError, match="colour_scale must be a number from 0.05 to 1.0"):
        ReconstructConfig(colour_scale=2)
    with pytest.raises(UnknownSettingError, match="unknown reconstruct setting"):
        reconstruct("/nonexistent", voxels=3)


def test_scenes_are_what_they_say():
    with pytest.raises(InputError, match="scene must be one of"):
        make_scene("teapot")
