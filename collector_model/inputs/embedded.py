"""Where the embedded default dataset lives: inside an installed wheel, or the checkout's ``data/``."""

from __future__ import annotations

from collector_model.data_dir import embedded_data_dir

#: The embedded data folder; a :class:`pathlib.Path` from a checkout and from an installed wheel.
DATA_DIR = embedded_data_dir()
