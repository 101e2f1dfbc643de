"""Plots in the paper's layout: output and set-point on top, control action below, and each
link's transmissions as tick marks under them (Figs. 4-7, 9, 10).

A :class:`Trace` is what one variant contributes to a figure; it comes from a
:class:`~etpc.simulate.SimResult` (:func:`trace_from_result`) or from a recording
(:meth:`etpc.io.recording.Recording.trace`). Matplotlib is imported with the Agg backend only
inside :func:`plot_traces`, so importing this module needs no display and stays light.

Figures are for papers and for screens: the format follows the file's extension
(:data:`FIGURE_FORMATS`: PNG at ``dpi``, PDF and SVG as vectors); every axis names its
quantity and unit (:func:`signal_units`); legends sit outside the data; colours are the
Okabe-Ito colour-blind-safe palette, one fixed colour per controller kind
(:data:`KIND_COLOURS`), so a kind looks the same in every figure. :func:`column_units` gives
the unit of each column of a run's log, for CSV headers such as ``y_s_rad`` and ``u_V``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Trace", "trace_from_result", "plot_traces", "display_units", "signal_units",
           "column_units", "unit_suffixed", "check_figure_path",
           "FIGURE_FORMATS", "KIND_COLOURS", "DEFAULT_DPI"]

FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
DEFAULT_DPI = 200

# Okabe & Ito (2008), the colour-blind-safe palette; black is kept for the set-point
_PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442")
KIND_COLOURS = {"proposed": "#0072B2", "nocomp": "#D55E00", "delayfree": "#009E73"}
# labels that name a kind in the paper's words (``etpc figures``)
_KIND_OF = {**{k: k for k in KIND_COLOURS}, "no compensation": "nocomp",
            "delay-free": "delayfree"}

_DIMENSIONLESS = "–"


def signal_units(scn: dict, angle: str | None = None) -> dict:
    """Display scale and unit of a scenario's signals.

    Parameters
    ----------
    scn : dict
        A scenario (validated, or the table read from a recording).
    angle : {"deg", "rad"}, optional
        Unit to show an angular output in; default: the set-point's unit (``reference.units``).

    Returns
    -------
    dict
        ``{"y_scale": float, "y": unit of y_s and r as shown, "y_log": unit of y_s in the
        log, "u": unit of the control action (``plant.input_units``)}``; "–" for a
        dimensionless quantity.

    Examples
    --------
    >>> signal_units({"reference": {"units": "deg"}})["y"]
    'deg'
    >>> signal_units({"reference": {"units": "deg"}}, angle="rad")["y_scale"]
    1.0
    >>> signal_units({})["u"]
    '–'
    """
    ref_units = scn.get("reference", {}).get("units", "raw")
    if angle not in (None, "deg", "rad"):
        raise ValueError(f"angle: expected 'deg' or 'rad', got {angle!r}")
    if ref_units in ("deg", "rad"):          # deg set-points are converted to rad on load
        shown = angle or ref_units
        y = {"y_scale": 180.0 / np.pi if shown == "deg" else 1.0, "y": shown, "y_log": "rad"}
    else:
        y = {"y_scale": 1.0, "y": _DIMENSIONLESS, "y_log": _DIMENSIONLESS}
    return {**y, "u": scn.get("plant", {}).get("input_units") or _DIMENSIONLESS}


def display_units(scn, angle=None):
    """(scale, unit) for plotting y_s and r (see :func:`signal_units`)."""
    units = signal_units(scn, angle)
    return units["y_scale"], units["y"]


def column_units(scn: dict) -> dict:
    """Unit of each column of a run's log (``etpc.simulate.LOG_COLUMNS``), for CSV headers.

    Returns
    -------
    dict
        Log key -> unit; "" for a count, an index or a flag, and "–" when the scenario's
        quantity is dimensionless. With :func:`unit_suffixed` this gives ``y_s_rad``.

    Examples
    --------
    >>> column_units({"reference": {"units": "deg"}})["y_s"]
    'rad'
    """
    units = signal_units(scn)
    y, u = units["y_log"], units["u"]
    return {"k": "", "t": "s", "r": y, "y_s": y, "y": y, "u_tilde": u, "u": u, "u_applied": u,
            "w": u, "d_sc": "samples", "d_ca": "samples", "sc_sent": "", "ca_sent": "",
            "violation_sc": "", "violation_ca": ""}


def unit_suffixed(name: str, unit: str) -> str:
    """CSV header of a column: ``name_unit`` (``y_s_rad``, ``u_V``), or ``name`` without one.

    Examples
    --------
    >>> unit_suffixed("y_s[0]", "rad"), unit_suffixed("k", ""), unit_suffixed("u", "–")
    ('y_s[0]_rad', 'k', 'u')
    """
    return f"{name}_{unit}" if unit and unit != _DIMENSIONLESS else name


def check_figure_path(path: str, option: str = "--plot") -> Path:
    """``path`` if its extension names a format of :data:`FIGURE_FORMATS`; else ValueError.

    Examples
    --------
    >>> check_figure_path("fig.svg").suffix
    '.svg'
    >>> check_figure_path("fig.bmp")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: --plot: expected a .png, .pdf or .svg file (...), got 'fig.bmp'
    """
    if Path(path).suffix.lower() not in FIGURE_FORMATS:
        raise ValueError(f"{option}: expected a .png, .pdf or .svg file (the format follows the "
                         f"extension), got {str(path)!r}")
    return Path(path)


@dataclass
class Trace:
    """One variant's signals for a figure.

    Attributes
    ----------
    label : str
    t : ndarray (N,)
        Sample times, s.
    r, y_s : ndarray (N, p_s)
        Set-point and controlled output.
    u : ndarray (N, m)
        Input applied by the actuator.
    sc_times, ca_times : ndarray
        Send times of the SC and CA packets, s.
    """

    label: str
    t: np.ndarray
    r: np.ndarray
    y_s: np.ndarray
    u: np.ndarray
    sc_times: np.ndarray
    ca_times: np.ndarray


def trace_from_result(label, result):
    """The :class:`Trace` of a :class:`~etpc.simulate.SimResult`."""
    log = result.log
    t = np.asarray(log["t"], dtype=float)
    return Trace(str(label), t, log["r"], log["y_s"], log["u_applied"],
                 t[np.asarray(log["sc_sent"], bool)], t[np.asarray(log["ca_sent"], bool)])


_STYLES = ("-", "--", "-.", ":")


def _colours(labels):
    """One colour per label: a controller kind's own (by kind or its paper label), then the
    palette's free colours for the other labels, in order."""
    fixed = [_KIND_OF.get(label.split("/")[-1], None) for label in labels]
    taken = {KIND_COLOURS[k] for k in fixed if k}
    free = iter([c for c in _PALETTE if c not in taken] + list(_PALETTE))
    return [KIND_COLOURS[k] if k else next(free) for k in fixed]


def plot_traces(traces, path, title="", y_scale=1.0, y_unit="", u_unit="", dpi=DEFAULT_DPI):
    """Draw ``traces`` in the paper's layout and write the figure in the extension's format.

    Parameters
    ----------
    traces : sequence of Trace
        One per variant, drawn in order; a controller kind has its colour of
        :data:`KIND_COLOURS`, other labels take the next free palette colour.
    path : str or Path
        Output ``.png``, ``.pdf`` or ``.svg``; written to a temporary file and renamed, so it
        is never half-written.
    title : str
    y_scale, y_unit : float, str
        Display scale and unit of y_s and r (see :func:`signal_units`).
    u_unit : str
        Unit of the control action.
    dpi : int
        Resolution of a PNG (and of the raster parts of a PDF/SVG).

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile, os
    >>> t = np.arange(50) * 0.1
    >>> tr = Trace("demo", t, np.ones((50, 1)), 1 - np.exp(-t)[:, None], np.exp(-t)[:, None],
    ...            t[::5], t[::3])
    >>> out = plot_traces([tr], os.path.join(tempfile.mkdtemp(), "demo.pdf"), "demo")
    >>> out.read_bytes()[:4]
    b'%PDF'
    """
    traces = list(traces)
    if not traces:
        raise ValueError("traces: expected at least one trace to plot")
    path = check_figure_path(path, "path")
    if int(dpi) < 1:
        raise ValueError(f"dpi: expected a whole number >= 1, got {dpi!r}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 2 * len(traces)
    fig, (ax_y, ax_u, ax_tx) = plt.subplots(
        3, 1, sharex=True, figsize=(8, 5.6 + 0.18 * rows), layout="constrained",
        gridspec_kw={"height_ratios": [3, 2, 0.35 + 0.22 * rows]})
    set_point_drawn = None
    colours = _colours([tr.label for tr in traces])
    for i, tr in enumerate(traces):
        colour, style = colours[i], _STYLES[i % len(_STYLES)]
        if set_point_drawn is None or not np.array_equal(tr.r, set_point_drawn):
            ax_y.step(tr.t, tr.r * y_scale, where="post", color="k", ls=":", lw=1.2,
                      label="set-point r" if set_point_drawn is None
                      else f"set-point r, {tr.label}")
            set_point_drawn = tr.r
        ax_y.plot(tr.t, tr.y_s * y_scale, color=colour, ls=style, lw=1.3, label=tr.label)
        ax_u.step(tr.t, tr.u, where="post", color=colour, ls=style, lw=1.1, label=tr.label)
        for j, times in enumerate((tr.sc_times, tr.ca_times)):
            row = rows - 1 - (2 * i + j)
            ax_tx.vlines(times, row + 0.1, row + 0.9, color=colour, lw=0.6)
    ax_y.set_ylabel(f"output y_s [{y_unit or _DIMENSIONLESS}]")
    ax_u.set_ylabel(f"applied input ū [{u_unit or _DIMENSIONLESS}]")
    # outside the axes, on the right: the data stay uncovered whatever their shape
    ax_y.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                borderaxespad=0.0, frameon=False)
    ax_tx.set_yticks([rows - 1 - r + 0.5 for r in range(rows)])
    ax_tx.set_yticklabels([f"{tr.label} {link}" for tr in traces for link in ("SC", "CA")],
                          fontsize="x-small")
    ax_tx.set_ylim(0, rows)
    ax_tx.set_ylabel("sent", fontsize="small")
    ax_tx.set_xlabel("time t [s]")
    t_end = max(float(tr.t[-1]) if len(tr.t) else 0.0 for tr in traces)
    ax_tx.set_xlim(0, max(t_end, 1e-9))
    for ax in (ax_y, ax_u):
        ax.grid(True, lw=0.4, alpha=0.6)
    if title:
        ax_y.set_title(title, fontsize="medium")
    fig.align_ylabels()
    from .outputs import atomic_path
    try:
        with atomic_path(path, keep_suffix=True) as tmp:
            # tight: the legend right of the axes is never cut at the edge
            fig.savefig(tmp, dpi=int(dpi), format=FIGURE_FORMATS[path.suffix.lower()],
                        bbox_inches="tight", pad_inches=0.08)
    finally:
        plt.close(fig)
    return path
