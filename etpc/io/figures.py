"""Plots in the paper's layout: output and set-point on top, control action below, and each
link's transmissions as tick marks under them (Figs. 4-7, 9, 10).

A :class:`Trace` is what one variant contributes to a figure; it comes from a
:class:`~etpc.simulate.SimResult` (:func:`trace_from_result`) or from a recording
(:meth:`etpc.io.recording.Recording.trace`). Matplotlib is imported with the Agg backend only
inside :func:`plot_traces`, so importing this module needs no display and stays light.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Trace", "trace_from_result", "plot_traces", "display_units"]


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


def display_units(scn):
    """(scale, unit) for plotting y_s and r: degrees when the scenario's set-point is in deg."""
    if scn.get("reference", {}).get("units") == "deg":
        return 180.0 / np.pi, "deg"
    return 1.0, ""


_STYLES = ("-", "--", "-.", ":")


def plot_traces(traces, path, title="", y_scale=1.0, y_unit=""):
    """Draw ``traces`` in the paper's layout and write a PNG.

    Parameters
    ----------
    traces : sequence of Trace
        One per variant, drawn in order (colour and line style change per variant).
    path : str or Path
        Output PNG; written to a temporary file and renamed, so it is never half-written.
    title : str
    y_scale, y_unit : float, str
        Display scale and unit of y_s and r (see :func:`display_units`).

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile, os
    >>> t = np.arange(50) * 0.1
    >>> tr = Trace("demo", t, np.ones((50, 1)), 1 - np.exp(-t)[:, None], np.exp(-t)[:, None],
    ...            t[::5], t[::3])
    >>> out = plot_traces([tr], os.path.join(tempfile.mkdtemp(), "demo.png"), "demo")
    >>> out.stat().st_size > 0
    True
    """
    traces = list(traces)
    if not traces:
        raise ValueError("traces: expected at least one trace to plot")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    rows = 2 * len(traces)
    fig, (ax_y, ax_u, ax_tx) = plt.subplots(
        3, 1, sharex=True, figsize=(8, 5.6 + 0.18 * rows),
        gridspec_kw={"height_ratios": [3, 2, 0.35 + 0.22 * rows]})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    set_point_drawn = None
    for i, tr in enumerate(traces):
        colour, style = colours[i % len(colours)], _STYLES[i % len(_STYLES)]
        if set_point_drawn is None or not np.array_equal(tr.r, set_point_drawn):
            ax_y.step(tr.t, tr.r * y_scale, where="post", color="k", ls=":", lw=1.2,
                      label="set-point" if set_point_drawn is None else f"set-point {tr.label}")
            set_point_drawn = tr.r
        ax_y.plot(tr.t, tr.y_s * y_scale, color=colour, ls=style, lw=1.3, label=tr.label)
        ax_u.step(tr.t, tr.u, where="post", color=colour, ls=style, lw=1.1, label=tr.label)
        for j, times in enumerate((tr.sc_times, tr.ca_times)):
            row = rows - 1 - (2 * i + j)
            ax_tx.vlines(times, row + 0.1, row + 0.9, color=colour, lw=0.6)
    ax_y.set_ylabel(f"output y_s [{y_unit}]" if y_unit else "output y_s")
    ax_y.legend(loc="best", fontsize="small", ncol=2)
    ax_u.set_ylabel("control action ū")
    ax_tx.set_yticks([rows - 1 - r + 0.5 for r in range(rows)])
    ax_tx.set_yticklabels([f"{tr.label} {link}" for tr in traces for link in ("SC", "CA")],
                          fontsize="x-small")
    ax_tx.set_ylim(0, rows)
    ax_tx.set_xlabel("time [s]")
    t_end = max(float(tr.t[-1]) if len(tr.t) else 0.0 for tr in traces)
    ax_tx.set_xlim(0, max(t_end, 1e-9))
    for ax in (ax_y, ax_u):
        ax.grid(True, lw=0.4, alpha=0.6)
    if title:
        ax_y.set_title(title, fontsize="medium")
    fig.align_ylabels()
    fig.tight_layout()
    from .outputs import atomic_path
    try:
        with atomic_path(path, keep_suffix=True) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path
