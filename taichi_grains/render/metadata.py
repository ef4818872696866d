"""Provenance for every output: the configs that made a figure, embedded and in a sidecar.

docs/architecture.md: "Every output file embeds the config that made it, so a PNG or NPZ can be
traced and
rerun." A figure saved with ``save_figure`` carries

* in a PNG, a text chunk ``taichi_grains`` holding the provenance JSON (read it back with
  ``read_png_metadata``); in a PDF, the same JSON in the ``Subject`` field;
* next to it, ``<name>.json`` with the same JSON (for every format, and for videos and GSD files).

The JSON is ``{"software": ..., "configs": [{"label": ..., "config": {...}, "resolved": {...},
"run": {...}}, ...], "figure": {...}}``. Here ``config`` is ``SimulationConfig.to_dict()`` (it
rebuilds the config through ``SimulationConfig.from_dict``), ``resolved`` holds the derived values
the run used, and ``run`` is the trajectory's run metadata. Files are written atomically.

The JSON is strict (RFC 8259; no bare ``NaN``/``Infinity`` tokens): non-finite floats are written as
``null``, NumPy scalars and arrays as numbers and lists, and any other object as its ``str``.

Figures are ``matplotlib.figure.Figure`` objects on an Agg canvas (``new_figure``): no pyplot, no
display, and the user's matplotlib backend is left alone.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..config import SimulationConfig
from ..io.atomic import atomic_write
from ..io.trajectory import Trajectory
from ..jsonutil import jsonable

PNG_KEY = "taichi_grains"
"""Name of the PNG text chunk that holds the provenance JSON."""


def _software() -> str:
    from .. import __version__

    return f"taichi_grains {__version__}"


def describe_source(source, label: str | None = None) -> dict:
    """Provenance entry of one source: a Trajectory, a SimulationConfig, a dict or None."""
    entry: dict = {}
    if label is not None:
        entry["label"] = str(label)
    if isinstance(source, Trajectory):
        entry["config"] = source.config.to_dict()
        entry["resolved"] = source.config.resolved()
        # The engine checkpoint (continuation bookkeeping, ~100 kB) is not provenance.
        entry["run"] = {k: v for k, v in source.metadata.items() if k != "checkpoint"}
    elif isinstance(source, SimulationConfig):
        entry["config"] = source.to_dict()
        entry["resolved"] = source.resolved()
    elif isinstance(source, Mapping):
        entry["config"] = dict(source)
    elif source is not None:
        raise TypeError(f"cannot record provenance of a {type(source).__name__}: give a"
                        " Trajectory, a SimulationConfig, a dict or None.")
    return entry


def provenance(sources=None, labels: Sequence[str] | None = None,
               extra: Mapping | None = None) -> dict:
    """The provenance document of a figure made from ``sources`` (one or a sequence)."""
    if sources is None:
        sources = []
    elif isinstance(sources, (Trajectory, SimulationConfig, Mapping)):
        sources = [sources]
    sources = list(sources)
    if labels is None:
        labels = [None] * len(sources)
    entries = [describe_source(s, lab) for s, lab in zip(sources, labels, strict=True)
               if s is not None]
    doc = {"software": _software(), "configs": entries}
    if extra:
        doc["figure"] = dict(extra)
    return doc





def provenance_json(doc: Mapping, indent: int | None = None) -> str:
    """The provenance document as strict JSON text (see the module docstring)."""
    return json.dumps(jsonable(doc), sort_keys=True, indent=indent, allow_nan=False)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, with the usual file mode."""
    atomic_write(path, lambda handle: handle.write(data))


def sidecar_path(path: str | os.PathLike) -> str:
    """``<name>.json`` next to ``path`` (``fig.png`` -> ``fig.json``)."""
    return os.path.splitext(os.fspath(path))[0] + ".json"


def write_sidecar(path: str | os.PathLike, doc: Mapping) -> str:
    """Write the provenance sidecar of ``path`` atomically; return its path."""
    side = sidecar_path(path)
    write_bytes(side, provenance_json(doc, indent=2).encode())
    return side


def new_figure(figsize=(8.0, 4.0), dpi: float = 150, layout: str | None = "constrained"):
    """A matplotlib ``Figure`` on an Agg canvas (no display, no pyplot state)."""
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | os.PathLike, sources=None, labels=None,
                extra: Mapping | None = None, dpi: float | None = None) -> str:
    """Save ``fig`` to ``path`` with its provenance embedded and in a sidecar; return ``path``.

    The format follows the suffix (``.png``, ``.pdf``, ``.svg``, ...). The figure keeps its size
    (no tight bounding box), so a ``figsize`` of (w, h) inches at ``dpi`` gives
    round(w dpi) x round(h dpi) pixels.
    """
    path = os.fspath(path)
    doc = provenance(sources, labels, extra)
    text = provenance_json(doc)
    fmt = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    if fmt == "png":
        metadata = {"Software": doc["software"], PNG_KEY: text}
    elif fmt == "pdf":
        metadata = {"Creator": doc["software"], "Subject": text}
    else:
        metadata = None
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi if dpi is not None else fig.dpi, metadata=metadata)
    write_bytes(path, buffer.getvalue())
    write_sidecar(path, doc)
    return path


def read_png_metadata(path: str | os.PathLike) -> dict:
    """The provenance JSON embedded in a PNG written by ``save_figure``."""
    from PIL import Image

    with Image.open(path) as image:
        image.load()
        text = image.text.get(PNG_KEY) if hasattr(image, "text") else image.info.get(PNG_KEY)
    if text is None:
        raise KeyError(f"{path}: no {PNG_KEY!r} text chunk (not written by save_figure?).")
    return json.loads(text)


def title_parameters(config: SimulationConfig | None) -> str:
    """A short parameter line for titles: N, f, Gamma, the restitution law."""
    if config is None:
        return ""
    return (f"N = {config.n_particles}, f = {config.frequency:g} Hz, Γ = {config.gamma:g},"
            f" {config.restitution.describe()}")
