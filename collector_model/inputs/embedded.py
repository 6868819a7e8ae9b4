"""Where the embedded default dataset lives: inside an installed wheel, or the checkout's ``data/``."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def embedded_data_dir():
    """Folder of the embedded dataset, example scenarios and synthetic logs.

    A wheel ships the top-level ``data/`` as the package resource ``collector_model/data``; a checkout
    (or an editable install) has no such resource and uses ``data/`` beside the package.

    Returns
    -------
    pathlib.Path
    """
    packaged = resources.files("collector_model") / "data"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "data"


#: The embedded data folder; a :class:`pathlib.Path` from a checkout and from an installed wheel.
DATA_DIR = embedded_data_dir()
