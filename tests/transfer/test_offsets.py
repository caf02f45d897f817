"""pointstyle.transfer.offsets: bounded free offsets, a mesh's heights along its normals, the fold barrier."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from pointstyle.mesh import Mesh
from pointstyle.prepare import normalise_cloud
from pointstyle.transfer.offsets import MeshOffsets, PointOffsets, bounded_offsets


def test_bounded_offsets_are_shorter_than_the_limit_and_linear_near_zero():
    raw = torch.tensor([[1e-4, 0.0, 0.0], [0.3, 0.4, 0.0], [30.0, 40.0, 0.0]], dtype=torch.float64)
    out = bounded_offsets(raw, 0.1)
    length = out.norm(dim=1)
    assert float(length.max()) <= 0.1 and float(length[1]) < 0.1  # tanh saturates at the limit
    torch.testing.assert_close(out[0], raw[0], rtol=1e-6, atol=0)  # tanh(x) ~ x: small offsets pass through
    torch.testing.assert_close(length[1], torch.tensor(0.1 * np.tanh(5.0), dtype=torch.float64))
    torch.testing.assert_close(out / length[:, None], raw / raw.norm(dim=1, keepdim=True))  # along raw
    assert torch.isfinite(torch.autograd.functional.jacobian(lambda r: bounded_offsets(r, 0.1),
                                                             torch.zeros(1, 3, dtype=torch.float64))).all()


def test_point_offsets_move_positions_and_come_back_in_the_content_frame(sphere64):
    c, centre, scale = normalise_cloud(sphere64, torch.float64)
    off = PointOffsets(c.xyz, 0.05)
    assert torch.equal(off.positions(c.xyz), c.xyz)  # zero at the start
    with torch.no_grad():
        off.raw[:, 2] = 1e-3
    moved = off.positions(c.xyz) - c.xyz
    torch.testing.assert_close(moved[:, 2], torch.full((len(c),), float(bounded_offsets(
        torch.tensor([[0, 0, 1e-3]], dtype=torch.float64), 0.05)[0, 2]), dtype=torch.float64))
    xyz, normals, vertex_offsets = off.to_result(sphere64, scale, torch.float64)
    assert vertex_offsets is None and off.fold_term is None
    torch.testing.assert_close(xyz - sphere64.xyz, moved * scale)  # scaled back to the content's units
    assert float((normals * sphere64.normals).sum(1).min()) > 0  # re-estimated, on the content's side


def _surface(subdivisions: int = 2, n: int = 600):
    mesh = Mesh.from_trimesh(trimesh.creation.icosphere(subdivisions=subdivisions), kind="trimesh")
    samples = mesh.sample(n, seed=0)
    c, centre, scale = normalise_cloud(samples.cloud, torch.float64)
    h = 0.02
    return samples, c, centre, scale, MeshOffsets(samples, centre, scale, h, torch.float64, 0.05)


def _fold_reference(off: MeshOffsets, d: torch.Tensor, tau: float = 0.5) -> float:
    """The barrier face by face, written out: relu(tau - c1 . c0 / |c0|^2)^2 / tau^2, mean."""
    v0, v1, f = off.v.numpy(), (off.v + d).numpy(), off.faces.numpy()
    total = 0.0
    for a, b, c in f:
        c0 = np.cross(v0[b] - v0[a], v0[c] - v0[a])
        c1 = np.cross(v1[b] - v1[a], v1[c] - v1[a])
        s = float(c1 @ c0 / (c0 @ c0))
        total += max(tau - s, 0.0) ** 2 / tau ** 2
    return total / len(f)


def test_the_fold_barrier_is_zero_until_a_face_shrinks_then_pushes_back():
    _, _, _, _, off = _surface()
    assert float(off.fold(torch.zeros_like(off.v))) == 0.0
    assert float(off.fold(0.01 * off.v)) == 0.0  # a gentle inflation folds nothing
    # pull two corners of face 0 towards the third: its normal shrinks as (1 - t)^2 of its rest length
    a, b, c = off.faces[0].tolist()
    d = torch.zeros_like(off.v)
    d[b] = off.v[a] - off.v[b]
    d[c] = off.v[a] - off.v[c]
    assert float(off.fold(0.2 * d)) == 0.0  # (0.8)^2 = 0.64 of its rest length: above tau = 0.5
    values = [float(off.fold(t * d)) for t in (0.4, 0.6, 0.8, 1.0)]
    assert 0 < values[0] < values[1] < values[2] < values[3]  # below tau, the further the dearer
    for t in (0.4, 1.0):
        assert float(off.fold(t * d)) == pytest.approx(_fold_reference(off, t * d), rel=1e-10)
    # and its gradient points back towards the unfolded face
    x = (0.8 * d).clone().requires_grad_(True)
    off.fold(x).backward()
    assert float(off.fold(x.detach() - 1e-3 * x.grad / x.grad.norm())) < values[2]


def test_mesh_offsets_move_the_samples_with_their_vertices():
    samples, c, centre, scale, off = _surface()
    assert torch.equal(off.positions(c.xyz), c.xyz) and float(off.fold_term()) == 0.0
    with torch.no_grad():
        off.raw.fill_(0.01)  # every vertex out along its (smoothed) normal
    moved = off.positions(c.xyz) - c.xyz
    d = off.vertex_displacement(off.limit)
    torch.testing.assert_close(moved, torch.sparse.mm(off.bary, d))  # barycentric with their face's vertices
    radial = (moved * c.xyz / c.xyz.norm(dim=1, keepdim=True)).sum(1)
    assert float(radial.min()) > 0  # outwards on a sphere
    assert float(d.norm(dim=1).max()) < off.limit  # bounded
    xyz, normals, vertex_offsets = off.to_result(samples.cloud.to(torch.float64), scale, torch.float64)
    np.testing.assert_allclose(vertex_offsets, d.detach().numpy() * float(scale), rtol=1e-12)
    np.testing.assert_allclose(xyz.numpy(), samples.cloud.xyz.double().numpy() + samples.matrix() @ vertex_offsets,
                               rtol=1e-12)
    assert float((normals * samples.cloud.normals.double()).sum(1).min()) > 0.9  # the displaced faces' normals
