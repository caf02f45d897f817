"""A corpus of bad inputs, through the CLI (``pointstyle.apps.cli.main``, in-process) and the API.

Each case is either

- **error**: it must raise (API) or exit 2 with ``pointstyle: error: ...`` (CLI)
  with an error of the expected type (for the CLI, read from the traceback that
  ``POINTSTYLE_TRACEBACK=1`` prints), and the message must name the argument,
  option or file; or
- **repaired**: a silent misread that is now read right, checked by value;

and in both cases nothing in the working folder may be created, removed or
changed (every file's bytes and mtime are compared before and after).

Every case names the exact :mod:`pointstyle.errors` class it expects (a bad
setting is a ``ConfigError``, a bad output path an ``OutputError`` of its kind,
and so on).
"""

from __future__ import annotations

import builtins
import hashlib
import importlib
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import pytest
import torch
from PIL import Image

import pointstyle
from pointstyle import PointCloud, errors
from pointstyle.apps.cli import main

N = 200  # points of the content: tiny, so a case that reaches the optimiser (steps=1) is fast


# ---------------------------------------------------------------------------- inputs
@pytest.fixture(scope="module")
def good():
    import trimesh

    cloud = PointCloud.from_trimesh(trimesh.creation.icosphere(subdivisions=3), N, seed=0)
    g = torch.Generator().manual_seed(0)
    cloud = cloud.with_rgb(torch.rand(N, 3, generator=g))
    yy, xx = np.mgrid[0:32, 0:32]
    on = ((xx + yy) // 4) % 2 == 0
    style = np.where(on[..., None], np.array([230, 120, 30]), np.array([20, 40, 110])).astype(np.uint8)
    return cloud, style


@pytest.fixture()
def d(tmp_path, good):
    """The working folder: ``content.ply``, ``style.png``, an existing ``existing.ply``, a file ``afile``,
    a folder ``adir.ply`` and an empty ``out`` folder."""
    cloud, style = good
    pointstyle.save(cloud, tmp_path / "content.ply")
    Image.fromarray(style).save(tmp_path / "style.png")
    (tmp_path / "existing.ply").write_bytes(b"precious")
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir.ply").mkdir()
    (tmp_path / "out").mkdir()
    return tmp_path


def _snapshot(root: Path) -> dict[str, Any]:
    """Every entry under ``root``: folders by name, files by bytes and mtime (folder mtimes move with
    the writability probe, which creates and removes a file at once)."""
    snap: dict[str, Any] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            snap[rel] = "dir"
        else:
            st = p.stat()
            snap[rel] = (st.st_size, st.st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
    return snap


def _unwritable(d: Path) -> Path:
    """A folder this process cannot write into (root ignores permission bits: /sys refuses it too)."""
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        if not os.path.isdir("/sys"):
            pytest.skip("running as root without /sys: no unwritable folder to test with")
        return Path("/sys")
    ro = d / "readonly"
    ro.mkdir(exist_ok=True)
    ro.chmod(0o555)
    return ro


def _ply_ascii(path: Path, rows: Sequence[Sequence[float]], colour: Optional[str] = None) -> Path:
    props = "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n" \
            "property float nz\n"
    if colour:
        props += f"property {colour} red\nproperty {colour} green\nproperty {colour} blue\n"
    head = f"ply\nformat ascii 1.0\nelement vertex {len(rows)}\n{props}end_header\n"

    def fmt(i: int, v: float) -> str:
        return str(int(v)) if colour in ("uchar", "ushort") and i >= 6 else repr(float(v))

    path.write_text(head + "".join(" ".join(fmt(i, v) for i, v in enumerate(r)) + "\n" for r in rows))
    return path


def _sphere_rows(n: int = N, offset: float = 0.0, colour: Optional[Sequence[float]] = None) -> list[list[float]]:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    rows = np.concatenate([x + offset, x], 1)
    if colour is not None:
        rows = np.concatenate([rows, np.tile(colour, (n, 1))], 1)
    return rows.tolist()


# ---------------------------------------------------------------------------- the cases
@dataclass
class Case:
    id: str
    kind: str  # "cli", "api" or "repaired"
    make: Callable[[Path], Any]  # cli: argv; api: a call; repaired: a call returning the value to check
    exc: type = Exception
    names: Callable[[Path], Sequence[str]] = lambda d: ()
    check: Optional[Callable[[Any, Path], None]] = None
    warns: Optional[str] = None
    marks: list = field(default_factory=list)


CASES: list[Case] = []


def cli(id, argv, exc, names, **kw):
    CASES.append(Case(id, "cli", argv, exc, names, **kw))


def api(id, call, exc, names, **kw):
    CASES.append(Case(id, "api", call, exc, names, **kw))


def repaired(id, call, check, **kw):
    CASES.append(Case(id, "repaired", call, check=check, **kw))


def transfer(d: Path, content="content.ply", style="style.png", output="out/r.ply", *extra) -> list[str]:
    return ["transfer", str(d / content), str(d / style), "--output", str(d / output), "--steps", "1", "--quiet",
            *extra]


def write(name: str, data: bytes):
    def make(d: Path) -> Path:
        (d / name).write_bytes(data)
        return d / name
    return make


def _binary_ply_with_inf(d: Path) -> Path:
    rows = np.asarray(_sphere_rows())
    p = pointstyle.save(PointCloud.create(rows[:, :3], rows[:, 3:]), d / "inf.ply")  # binary, double x y z
    data = bytearray(p.read_bytes())
    body = data.index(b"end_header\n") + len(b"end_header\n")
    data[body:body + 8] = np.array([np.inf], dtype="<f8").tobytes()  # the first point's x
    p.write_bytes(bytes(data))
    return p


GARBAGE = b"\x00\x01\x02 this is not what the extension says \xff\xfe" * 4

# -- CLI: bad input files
cli("missing content", lambda d: transfer(d, "nothere.ply"), errors.InputFileNotFoundError, lambda d: ["nothere.ply"])
cli("missing style", lambda d: transfer(d, style="nothere.png"), errors.InputFileNotFoundError,
    lambda d: ["nothere.png"])
cli("empty content ply", lambda d: (write("e.ply", b"")(d), transfer(d, "e.ply"))[1], errors.FileFormatError,
    lambda d: ["e.ply", "empty"])
cli("empty style png", lambda d: (write("e.png", b"")(d), transfer(d, style="e.png"))[1], errors.FileFormatError,
    lambda d: ["e.png", "empty"])
for ext in (".ply", ".png", ".obj"):
    cli(f"garbage {ext}", lambda d, ext=ext: (write(f"g{ext}", GARBAGE)(d),
                                              transfer(d, f"g{ext}") if ext != ".png" else
                                              transfer(d, style=f"g{ext}"))[1],
        errors.FileFormatError, lambda d, ext=ext: [f"g{ext}"])
cli("truncated binary ply", lambda d: (write("cut.ply", (d / "content.ply").read_bytes()[:900])(d),
                                       transfer(d, "cut.ply"))[1], errors.FileFormatError,
    lambda d: ["cut.ply", "truncated"])
cli("directory as content", lambda d: transfer(d, "adir.ply"), errors.FileFormatError,
    lambda d: ["adir.ply", "directory"])
cli("unknown input extension", lambda d: (write("c.foo", b"1 2 3\n")(d), transfer(d, "c.foo"))[1],
    errors.FileFormatError, lambda d: ["c.foo", "extension"])
cli("NaN coordinates", lambda d: (_ply_ascii(d / "nan.ply", [[float("nan"), 0, 0, 0, 0, 1]] + _sphere_rows()),
                                  transfer(d, "nan.ply"))[1], errors.NonFiniteError, lambda d: ["nan.ply", "NaN"])
cli("inf coordinates", lambda d: (_binary_ply_with_inf(d), transfer(d, "inf.ply"))[1], errors.NonFiniteError,
    lambda d: ["inf.ply", "infinite"])
for n in (1, 2):
    cli(f"{n} point content", lambda d, n=n: (_ply_ascii(d / f"p{n}.ply", _sphere_rows(n)),
                                              transfer(d, f"p{n}.ply"))[1],
        errors.InputError, lambda d, n=n: ["content", f"{n} point"])
cli("coincident content", lambda d: (_ply_ascii(d / "same.ply", [[1, 2, 3, 0, 0, 1]] * 50), transfer(d, "same.ply"))[1],
    errors.InputError, lambda d: ["same.ply", "coincide"])
cli("coincident style", lambda d: (_ply_ascii(d / "same.ply", [[1, 2, 3, 0, 0, 1]] * 50),
                                   transfer(d, style="same.ply"))[1], errors.InputError,
    lambda d: ["same.ply", "coincide"])

# -- CLI: bad options (StyleConfig's checks: a ConfigError naming the field)
for v in ("0", "-1"):
    cli(f"--steps {v}", lambda d, v=v: transfer(d)[:-3] + ["--steps", v, "--quiet"], errors.ConfigError,
        lambda d: ["steps"])
for v in ("0", "-1", "inf", "nan"):
    cli(f"--style-scale {v}", lambda d, v=v: transfer(d, "content.ply", "style.png", "out/r.ply", "--style-scale", v),
        errors.ConfigError, lambda d: ["style_scale"])
for opt, field_ in (("--network", "network"), ("--style-loss", "style_loss"), ("--optimizer", "optimizer"),
                    ("--method", "--method"), ("--layers", "layers")):
    cli(f"unknown {opt}", lambda d, opt=opt: transfer(d, "content.ply", "style.png", "out/r.ply", opt, "nope"),
        errors.ConfigError, lambda d, f=field_: [f, "nope"] if f != "--method" else [f])
cli("--points 0", lambda d: transfer(d, "content.ply", "style.png", "out/r.ply", "--points", "0"), errors.InputError,
    lambda d: ["points"])

# -- CLI: bad outputs, refused before any input is read
cli("output is a folder", lambda d: transfer(d, output="adir.ply"), errors.OutputError,
    lambda d: ["--output", "adir.ply", "folder"])
cli("output is a folder, --force", lambda d: transfer(d, "content.ply", "style.png", "adir.ply", "--force"),
    errors.OutputError, lambda d: ["--output", "adir.ply", "folder"])
cli("file as output folder", lambda d: transfer(d, output="afile/r.ply"), errors.OutputError,
    lambda d: ["--output", "afile", "not a folder"])
cli("unwritable output folder", lambda d: transfer(d)[:3] + ["--output", str(_unwritable(d) / "r.ply"), "--steps", "1"],
    errors.OutputError, lambda d: ["--output", "not writable"])
cli("missing output folder", lambda d: transfer(d, output="nowhere/r.ply"), errors.OutputFolderNotFoundError,
    lambda d: ["--output", "nowhere"])
cli(".txt output", lambda d: transfer(d, output="out/r.txt"), errors.OutputFormatError,
    lambda d: ["--output", "r.txt", ".txt"])
cli("existing output without --force", lambda d: transfer(d, output="existing.ply"), errors.OutputExistsError,
    lambda d: ["--output", "existing.ply", "--force"])
cli("--render not png", lambda d: transfer(d, "content.ply", "style.png", "out/r.ply", "--render", str(d / "out/s.jpg")),
    errors.OutputFormatError, lambda d: ["--render", "s.jpg"])
cli("--render into a file", lambda d: transfer(d, "content.ply", "style.png", "out/r.ply", "--render",
                                               str(d / "afile/s.png")), errors.OutputError, lambda d: ["--render", "afile"])
cli("render --output jpg", lambda d: ["render", str(d / "content.ply"), "--output", str(d / "out/r.jpg")],
    errors.OutputFormatError, lambda d: ["--output", "r.jpg"])
cli("render missing cloud", lambda d: ["render", str(d / "ghost.ply"), "--output", str(d / "out/r.png")],
    errors.InputFileNotFoundError, lambda d: ["ghost.ply"])
cli("networks eval --json txt", lambda d: ["networks", "eval", "local", "--json", str(d / "out/r.txt"), "--quiet"],
    errors.OutputFormatError, lambda d: ["--json", "r.txt"])
cli("demo --out is a file", lambda d: ["demo", "--out", str(d / "afile"), "--steps", "1", "--quiet"],
    errors.OutputError, lambda d: ["--out", "afile"])


# -- API: load / save
def _load(name):
    return lambda d: (lambda: pointstyle.load(d / name))


api("load missing", _load("nothere.ply"), errors.InputFileNotFoundError, lambda d: ["nothere.ply"])
api("load empty obj", lambda d: (write("e.obj", b"")(d), _load("e.obj")(d))[1], errors.FileFormatError,
    lambda d: ["e.obj", "empty"])
api("load garbage png", lambda d: (write("g.png", GARBAGE)(d), _load("g.png")(d))[1], errors.FileFormatError,
    lambda d: ["g.png"])
api("load header-only ply", lambda d: (write("h.ply", b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\n"
                                                     b"property float y\nproperty float z\nend_header\n")(d),
                                       _load("h.ply")(d))[1], errors.FileFormatError, lambda d: ["h.ply", "truncated"])
api("load directory", _load("adir.ply"), errors.FileFormatError, lambda d: ["adir.ply"])
api("load points=0", lambda d: (lambda: pointstyle.load(d / "content.ply", points=0)), errors.InputError,
    lambda d: ["points"])


def _save(name, force=False, what=None):
    def make(d):
        cloud = pointstyle.load(d / "content.ply")
        target = (_unwritable(d) / "c.ply") if name == "<unwritable>" else d / name
        return lambda: pointstyle.save(cloud if what is None else what, target, force=force)
    return make


api("save .txt", _save("out/c.txt"), errors.OutputFormatError, lambda d: ["c.txt", ".txt"])
api("save existing", _save("existing.ply"), errors.OutputExistsError, lambda d: ["existing.ply"])
api("save onto a folder", _save("adir.ply", force=True), errors.OutputError, lambda d: ["adir.ply", "folder"])
api("save into a file", _save("afile/c.ply"), errors.OutputError, lambda d: ["afile", "not a folder"])
api("save unwritable", _save("<unwritable>"), errors.OutputError, lambda d: ["not writable"])
api("save missing folder", _save("nowhere/c.ply"), errors.OutputFolderNotFoundError, lambda d: ["nowhere"])
api("save not a cloud", _save("out/c.ply", what=np.zeros((4, 3))), errors.InputTypeError, lambda d: ["cloud"])

# -- API: PointCloud
_OK = np.random.default_rng(0).normal(size=(10, 3))
_UP = np.tile([0.0, 0.0, 1.0], (10, 1))


def _create(*args, **kw):
    return lambda d: (lambda: PointCloud.create(*args, **kw))


api("NaN xyz", _create(np.where(np.arange(10)[:, None] == 3, np.nan, _OK), _UP), errors.NonFiniteError,
    lambda d: ["xyz", "NaN"])
api("inf normals", _create(_OK, np.where(np.arange(10)[:, None] == 3, np.inf, _UP)), errors.NonFiniteError,
    lambda d: ["normals"])
api("xyz (N, 2)", _create(np.zeros((10, 2))), errors.InputError, lambda d: ["xyz", "(N, 3)"])
api("rgb wrong rows", _create(_OK, _UP, np.zeros((9, 3))), errors.InputError, lambda d: ["rgb", "(10, 3)"])
api("rgb out of range", _create(_OK, _UP, np.full((10, 3), -0.5)), errors.InputError, lambda d: ["rgb"])
api("0 points", _create(np.zeros((0, 3))), errors.InputError, lambda d: ["xyz", "empty"])
api("2 points, no normals", _create(_OK[:2]), errors.InputError, lambda d: ["xyz", "2 point"])
api("strings as xyz", _create([["a", "b", "c"]]), errors.InputTypeError, lambda d: ["xyz"])
api("bare PointCloud from numpy", lambda d: (lambda: PointCloud(_OK, _UP, _UP)), errors.InputTypeError,
    lambda d: ["xyz", "float tensor"])


# -- API: stylize (StyleConfig's checks: a ConfigError naming the field)
def _stylize(content=None, style=None, **kw):
    def make(d):
        c = pointstyle.load(d / "content.ply") if content is None else content(d)
        s = d / "style.png" if style is None else style(d)
        return lambda: pointstyle.stylize(c, s, **{"steps": 1, "progress": False, **kw})
    return make


for steps in (0, -3):
    api(f"stylize steps={steps}", _stylize(steps=steps), errors.ConfigError, lambda d: ["steps"])
for steps in (float("nan"), 2.5):
    api(f"stylize steps={steps}", _stylize(steps=steps), errors.ConfigError, lambda d: ["steps"])
for v in (0.0, -1.0, float("inf"), float("nan")):
    api(f"stylize style_scale={v}", _stylize(style_scale=v), errors.ConfigError, lambda d: ["style_scale"])
for name, value in (("network", "nope"), ("style_loss", "nope"), ("method", "nope"), ("layers", ["nope"])):
    api(f"stylize unknown {name}", _stylize(**{name: value}), errors.ConfigError,
        lambda d, n=name: [n, "nope"])
api("stylize 2-point content", _stylize(content=lambda d: PointCloud.create(_OK[:2], _UP[:2])), errors.InputError,
    lambda d: ["content", "2 point"])
api("stylize coincident content", _stylize(content=lambda d: PointCloud.create(np.ones((30, 3)), np.tile(_UP[:1], (30, 1)))),
    errors.InputError, lambda d: ["content", "coincide"])
api("stylize (N, 3) coincident array as style", _stylize(style=lambda d: np.zeros((50, 3))), errors.InputError,
    lambda d: ["style", "coincide"])
api("stylize (N, 4) array as style", _stylize(style=lambda d: np.zeros((50, 4))), errors.InputError,
    lambda d: ["style", "(50, 4)"])
api("stylize NaN image style", _stylize(style=lambda d: np.full((16, 16, 3), np.nan)), errors.NonFiniteError,
    lambda d: ["style", "NaN"])


# -- repaired: silent misreads now read right
def _float_colour_ply(d: Path) -> Path:
    return _ply_ascii(d / "fc.ply", _sphere_rows(colour=(0.9, 0.6, 0.3)), colour="float")


def _check_float_colours(cloud, d):
    np.testing.assert_allclose(cloud.rgb.numpy().mean(0), [0.9, 0.6, 0.3], atol=1e-6)  # not 1/255 of that


def loads(make_file: Callable[[Path], Path]) -> Callable[[Path], Callable[[], PointCloud]]:
    """The file is written first (before the snapshot); the call only reads it."""
    def make(d: Path) -> Callable[[], PointCloud]:
        p = make_file(d)
        return lambda: pointstyle.load(p)
    return make


repaired("float 0-1 PLY colours", loads(_float_colour_ply), _check_float_colours)
repaired("ushort PLY colours", loads(lambda d: _ply_ascii(d / "us.ply", _sphere_rows(colour=(65535, 32768, 0)),
                                                          colour="ushort")),
    lambda c, d: np.testing.assert_allclose(c.rgb.numpy().mean(0), [1.0, 32768 / 65535, 0.0], atol=1e-6))


def _transfer_with_float_style(d: Path):
    _float_colour_ply(d)
    out = d / "out" / "r.ply"
    argv = transfer(d, "content.ply", "fc.ply", "out/r.ply", "--method", "reinhard")
    return lambda: (main(argv), pointstyle.load(out))


def _check_transfer_float_style(res, d):
    rc, cloud = res
    assert rc == 0
    # the style is a flat colour (0.9, 0.6, 0.3): read as 1/255 of it, the result was black
    np.testing.assert_allclose(cloud.rgb.numpy().mean(0), [0.9, 0.6, 0.3], atol=0.03)
    for p in ("out/r.ply", "out/r.json"):  # the outputs the command was asked for
        (d / p).unlink()


repaired("float-colour PLY style through transfer", _transfer_with_float_style, _check_transfer_float_style)


def _grey16(d: Path) -> Path:
    Image.fromarray((np.linspace(0.1, 0.3, 64).reshape(8, 8) * 65535).round().astype(np.uint16)).save(d / "g16.png")
    return d / "g16.png"


repaired("16-bit greyscale PNG", loads(_grey16),
         lambda c, d: np.testing.assert_allclose(c.rgb.numpy()[:, 0], np.linspace(0.1, 0.3, 64), atol=1e-5))


def _rgba(d: Path) -> Path:
    a = np.zeros((8, 8, 4), dtype=np.uint8)
    a[..., :3] = (0, 0, 0)
    a[:, :4, 3] = 255  # left half opaque black, right half transparent black
    Image.fromarray(a, "RGBA").save(d / "rgba.png")
    return d / "rgba.png"


repaired("transparent PNG", loads(_rgba),
         lambda c, d: np.testing.assert_allclose(c.rgb.numpy().mean(), 0.5, atol=1e-6))  # over white


def _huge(d: Path) -> Path:
    Image.fromarray(np.full((1200, 1000, 3), 77, dtype=np.uint8)).save(d / "huge.png")
    return d / "huge.png"


def _check_huge(c, d):
    from pointstyle.io import MAX_IMAGE_PIXELS

    assert len(c) <= MAX_IMAGE_PIXELS < 1200 * 1000
    np.testing.assert_allclose(c.rgb.numpy(), 77 / 255, atol=1e-6)


repaired("huge image", loads(_huge), _check_huge, warns="max_pixels")


def _far(d: Path, offset: float) -> Callable[[], Any]:
    rows = np.asarray(_sphere_rows())
    pointstyle.save(PointCloud.create(rows[:, :3] + offset, dtype=torch.float64), d / "far.ply")  # normals estimated
    return lambda: pointstyle.load(d / "far.ply")


def _check_far(c, d, offset):
    rows = np.asarray(_sphere_rows())
    assert c.xyz.dtype == torch.float64
    np.testing.assert_array_equal(c.xyz.numpy(), rows[:, :3] + offset)  # not moved, not collapsed
    assert np.abs((c.normals.numpy() * rows[:, 3:]).sum(1)).min() > 0.95  # radial normals, estimated far out


for off in (1e6, 1e9):
    repaired(f"offset {off:g} coordinates", lambda d, off=off: _far(d, off), lambda c, d, off=off: _check_far(c, d, off))


# ---------------------------------------------------------------------------- the test
def _cli_error_class(err: str) -> type:
    """The class of the exception whose traceback ``POINTSTYLE_TRACEBACK=1`` printed last."""
    lines = err.rstrip("\n").splitlines()
    for line in reversed(lines[:-1]):
        m = re.match(r"^([A-Za-z_][\w.]*)(: |$)", line)
        if m and not line.startswith("pointstyle: "):
            name = m.group(1)
            if "." in name:
                mod, _, cls = name.rpartition(".")
                return getattr(importlib.import_module(mod), cls)
            return getattr(builtins, name)
    raise AssertionError(f"no traceback in {err!r}")


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in CASES])
def test_bad_input(case: Case, d, capsys, monkeypatch):
    made = case.make(d)
    before = _snapshot(d)
    if case.kind == "cli":
        monkeypatch.setenv("POINTSTYLE_TRACEBACK", "1")
        rc = main(made)
        err = capsys.readouterr().err
        assert rc == 2, err
        last = err.rstrip("\n").splitlines()[-1]
        assert last.startswith("pointstyle: error: "), err
        cls = _cli_error_class(err)
        assert cls is case.exc, f"{cls.__name__} is not {case.exc.__name__}: {last}"
        for name in case.names(d):
            assert name in last, f"{name!r} not named in {last!r}"
    elif case.kind == "api":
        with pytest.raises(case.exc) as info:
            made()
        assert type(info.value) is case.exc, f"{type(info.value).__name__} is not {case.exc.__name__}"
        for name in case.names(d):
            assert name in str(info.value), f"{name!r} not named in {str(info.value)!r}"
    else:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            value = made()
        if case.warns:
            assert any(case.warns in str(w.message) for w in seen), [str(w.message) for w in seen]
        case.check(value, d)
    assert _snapshot(d) == before, "a bad input must leave every file as it was"


def test_corpus_size():
    kinds = {k: sum(c.kind == k for c in CASES) for k in ("cli", "api", "repaired")}
    assert len(CASES) >= 40, kinds
    assert kinds["repaired"] >= 5
