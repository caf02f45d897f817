"""pointstyle: point-native neural style transfer for coloured 3-D point clouds.

>>> import pointstyle
>>> content = pointstyle.load("bunny.ply")
>>> result = pointstyle.stylize(content, "style.png", steps=40)
>>> pointstyle.save(result.cloud, "bunny_styled.ply")
"""

from ._version import __version__
from . import errors
from .cloud import PointCloud
from .config import StyleConfig, StyleResult
from .errors import PointstyleError
from .io import load, save
from .render import render, sheet
from .stylize import evaluate_result, stylize

__all__ = ["PointCloud", "load", "save", "stylize", "evaluate_result", "StyleConfig", "StyleResult", "render",
           "sheet", "errors", "PointstyleError", "__version__"]
