"""Where the embedded default dataset lives (a module of its own: finding it imports nothing else)."""

from __future__ import annotations

import hashlib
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
    return Path(__file__).resolve().parents[1] / "data"


#: The embedded example work profile: the default profile of the design optimiser and the engine sizing.
EXAMPLE_PROFILE = embedded_data_dir() / "work_profile_example.csv"


def embedded_data_digest():
    """SHA-256 (hex) of the embedded dataset's tables and constants (every CSV and TOML file of its folder, by name
    and bytes): what the default calibration is fitted to, known without fitting it."""
    h = hashlib.sha256()
    for path in sorted(embedded_data_dir().glob("*")):
        if path.suffix in (".csv", ".toml") and path.is_file():
            h.update(path.name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()
