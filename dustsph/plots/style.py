"""One shared figure style for dustsph (headless: figures are built on the Agg canvas, never with pyplot).

``new_figure`` makes a :class:`matplotlib.figure.Figure` with the style applied and a constrained layout that
leaves a strip at the bottom for notes; ``save_figure`` writes PNG (for the report) and PDF (for papers), each
atomically (temporary file, then rename). No global backend is switched: importing this module does not touch
pyplot or the user's matplotlib state.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..atomic import atomic_path

STYLE = {
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.3,
    "image.cmap": "inferno",
    "savefig.dpi": 150,
    "figure.dpi": 100,
    "pdf.fonttype": 42,
    "mathtext.default": "regular",
    "axes.prop_cycle": mpl.cycler(
        color=["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000"]
    ),
}
DENSITY_CMAP = "inferno"
VELOCITY_CMAP = "RdBu_r"
FORMATS = ("png", "pdf")
NOTE_STRIP_IN = 0.32  # inches kept free at the bottom of every figure for two lines of notes


@contextlib.contextmanager
def figure_style():
    """Context manager applying :data:`STYLE` (matplotlib.rc_context)."""
    with mpl.rc_context(STYLE):
        yield


def new_figure(width_in: float, height_in: float, compressed: bool = False) -> Figure:
    """A styled Figure on an Agg canvas with constrained layout above a note strip (``compressed`` for grids
    of fixed-aspect panels such as face-on maps)."""
    with figure_style():
        fig = Figure(figsize=(width_in, height_in), layout="compressed" if compressed else "constrained")
        FigureCanvasAgg(fig)
        strip = min(NOTE_STRIP_IN / height_in, 0.2)
        fig.get_layout_engine().set(rect=(0.0, strip, 1.0, 1.0 - strip))
    return fig


def add_notes(fig: Figure, params: str = "", missing: str = "") -> None:
    """Notes in the bottom strip: run parameters (grey, bottom line) and sizes left out (red, above it)."""
    h = fig.get_figheight()
    with figure_style():
        if params:
            fig.text(0.01, 0.04 / h, params, ha="left", va="bottom", fontsize=6.5, color="0.35")
        if missing:
            fig.text(0.01, 0.17 / h, missing, ha="left", va="bottom", fontsize=6.5, color="#B22222")


def output_paths(out, formats=FORMATS) -> list[Path]:
    """PNG and PDF paths for an output stem (a trailing .png/.pdf on ``out`` is dropped)."""
    out = Path(out)
    if out.suffix.lower() in (".png", ".pdf"):
        out = out.with_suffix("")
    return [out.with_name(f"{out.name}.{fmt}") for fmt in formats]


def save_figure(fig: Figure, out, formats=FORMATS) -> list[Path]:
    """Write ``fig`` as ``out.png`` and ``out.pdf`` (atomically). Returns the paths written."""
    paths = output_paths(out, formats)
    with figure_style():
        for path in paths:
            with atomic_path(path, suffix=path.suffix) as tmp:
                fig.savefig(tmp, format=path.suffix[1:])
    return paths


def pretty_size(label: str) -> str:
    """'100um' -> '100 μm', '1cm' -> '1 cm'."""
    for unit, shown in (("um", "μm"), ("mm", "mm"), ("cm", "cm"), ("nm", "nm"), ("km", "km"), ("m", "m")):
        if label.endswith(unit):
            return f"{label[: -len(unit)]} {shown}"
    return label
