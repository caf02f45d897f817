"""The package's layers: which package may import which.

Read bottom up, each row may use the rows below it and never one above; two
packages of one row do not use each other. The import graph is read from the
source (function-level imports included) by ``test_imports.import_graph``, which
also holds that no module imports another in a circle.

A new module must be given a row here: the test names any module it cannot place.
"""

from __future__ import annotations

from test_imports import import_graph

#: bottom first; each row maps a package name to the modules it holds (a name covers its submodules)
ROWS: tuple[dict[str, tuple[str, ...]], ...] = (
    {"errors": ("pointstyle.errors", "pointstyle._version")},  # the exception classes, the version string
    {"ops": ("pointstyle.ops",)},  # arrays in, arrays out: geometry, determinism, files, VGG19 weights
    {"core": ("pointstyle.cloud", "pointstyle.mesh", "pointstyle.texture", "pointstyle.capture")},  # the data types: PointCloud, Mesh (and its texture atlas), Capture
    {"io": ("pointstyle.grid", "pointstyle.io", "pointstyle.render")},  # one way in, one way out; image <-> grid
    {"losses": ("pointstyle.losses",)},  # losses/ in the repository
    {"networks": ("pointstyle.networks",),  # networks/ in the repository
     "metrics": ("pointstyle.metrics",)},  # network-free scores (and VGG19 view losses)
    {"pipeline": ("pointstyle.config", "pointstyle.prepare", "pointstyle.pyramid", "pointstyle.colour_field",
                  "pointstyle.optim", "pointstyle.transfer",  # pointstyle's own method, its settings and result
                  "pointstyle.reconstruct")},  # photos in: a capture to a coloured surface
    {"baselines": ("pointstyle.baselines",)},  # the published methods it is measured against
    {"methods": ("pointstyle.methods", "pointstyle.stylize", "pointstyle.photos")},  # the registry, the front doors
    {"data": ("pointstyle.data",)},  # the demo, the named pairs, the metric-calibration corpus
    {"apps": ("pointstyle.apps",)},  # cli, sweep, bench and the runner they share
    {"face": ("pointstyle",)},  # pointstyle/__init__.py: what `import pointstyle` shows
)


def _owner(module: str, rows=ROWS) -> tuple[int, str] | None:
    """``(row, package)`` of a module: the longest name of ``rows`` it falls under."""
    best: tuple[int, str, str] | None = None
    for r, row in enumerate(rows):
        for package, names in row.items():
            for name in names:
                if (module == name or module.startswith(name + ".")) and (best is None or len(name) > len(best[2])):
                    best = (r, package, name)
    return None if best is None else best[:2]


def violations(graph: dict[str, set[str]], rows=ROWS) -> list[str]:
    """Every import that goes up a row or across a row, as ``"a (row) imports b (row)"``."""
    out = []
    for module, targets in sorted(graph.items()):
        r, pkg = _owner(module, rows)
        for t in sorted(targets):
            tr, tpkg = _owner(t, rows)
            if tpkg == pkg or tr < r:
                continue
            where = "above it" if tr > r else "beside it"
            out.append(f"{module} ({pkg}) imports {t} ({tpkg}, {where})")
    return out


def test_every_module_has_a_row():
    unplaced = sorted(m for m in import_graph() if _owner(m) is None)
    assert unplaced == [], f"give these modules a row in tests/test_layers.py ROWS: {unplaced}"


def test_no_import_goes_up_or_across():
    bad = violations(import_graph())
    assert bad == [], "layering broken:\n" + "\n".join(bad)


def test_only_the_registry_imports_a_baseline():
    """Baselines sit at the top beside the apps: the library reaches them through ``pointstyle.methods``."""
    g = import_graph()
    users = sorted(m for m, ts in g.items() if not m.startswith("pointstyle.baselines")
                   and any(t == "pointstyle.baselines" or t.startswith("pointstyle.baselines.") for t in ts))
    assert users == ["pointstyle.methods"], users


def test_the_low_layer_imports_only_errors():
    g = import_graph()
    for m, ts in g.items():
        if m.startswith("pointstyle.ops"):
            assert all(t.startswith("pointstyle.ops") or t == "pointstyle.errors" for t in ts), (m, ts)


def test_a_planted_violation_is_found():
    rows = ({"a": ("p.a",)}, {"b": ("p.b",), "c": ("p.c",)}, {"d": ("p.d",)})
    assert violations({"p.a": {"p.b"}, "p.b": {"p.a"}, "p.c": set(), "p.d": {"p.c"}}, rows) == \
        ["p.a (a) imports p.b (b, above it)"]
    assert violations({"p.b.x": {"p.c.y", "p.b.z"}}, rows) == ["p.b.x (b) imports p.c.y (c, beside it)"]
    assert _owner("p.b.x.y", rows) == (1, "b") and _owner("q", rows) is None
