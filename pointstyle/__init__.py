"""pointstyle: point-native neural style transfer for coloured 3-D point clouds.

>>> import pointstyle
>>> content = pointstyle.load("bunny.ply")
>>> result = pointstyle.stylize(content, "style.png", steps=40)
>>> pointstyle.save(result.cloud, "bunny_styled.ply")

From masked, calibrated photos (IDR's layout or a COLMAP model):

>>> rec = pointstyle.reconstruct("scan105/")          # a coloured cloud and mesh
>>> pointstyle.photos("scan105/", "style.jpg", "out/")  # reconstructed, stylised, shown from every photo
>>> pointstyle.view("bunny_styled.ply", "style.png")   # in 3-D in the browser (html="x.html": one file)
"""

from ._version import __version__
from .ops import determinism

# before anything computes: MKL takes its reproducibility mode only before its first computation
determinism.enable_strict_cnr()

from . import errors  # noqa: E402
from .capture import Capture, read_capture  # noqa: E402
from .cloud import PointCloud  # noqa: E402
from .config import StyleConfig, StyleResult  # noqa: E402
from .errors import PointstyleError  # noqa: E402
from .io import load, save  # noqa: E402
from .photos import photos  # noqa: E402
from .reconstruct import ReconstructConfig, Reconstruction, reconstruct  # noqa: E402
from .render import render, sheet  # noqa: E402
from .stylize import evaluate_result, stylize  # noqa: E402
from .apps.view import view  # noqa: E402

__all__ = ["PointCloud", "load", "save", "stylize", "evaluate_result", "StyleConfig", "StyleResult", "render",
           "sheet", "read_capture", "Capture", "reconstruct", "ReconstructConfig", "Reconstruction", "photos", "errors",
           "PointstyleError", "view", "__version__"]
