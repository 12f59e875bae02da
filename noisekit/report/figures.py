"""Figure helpers shared by the report pages (presentation layer): a fixed layout and plain
log-axis labels, so that a page's figures cost about one draw each.

What a figure of the report pages cost in matplotlib, besides drawing it once: ``tight_layout``
measures every axis (an extra pass over all ticks and labels); the default log-axis labels are
mathtext (``$10^{-3}$``), parsed per label; each titled axes measures its y axis once more to
place the title; and a log axis over five decades carries 40 minor ticks, each a set of
artists. Here:

- :func:`subplots` makes axes whose titles sit at a fixed height (``axes.titley = 1``: just
  above the axes, where the automatic placement puts them when no tick labels or offset
  text are on top);
- :func:`log_scale` / :func:`plain_log_labels` write plain-text labels (``0.001``, ``0.03``,
  or ``10⁻⁵``, ``3×10⁻⁵`` with Unicode superscripts) on the ticks that matplotlib itself
  would label, and keep minor ticks only on axes spanning at most
  :data:`MINOR_TICK_DECADES` decades (where they carry the labels between decades);
- :func:`finish` lays the figure out with fixed margins in inches, then saves it.
"""

from __future__ import annotations

import math

__all__ = ["pyplot", "subplots", "log_label", "log_scale", "plain_log_labels", "finish",
           "MINOR_TICK_DECADES", "DECIMAL_RANGE"]

#: Minor ticks (2 ... 9 times each power of ten) on log axes spanning at most this many
#: decades; wider axes show the decades only (matplotlib drops them from ten decades on).
MINOR_TICK_DECADES = 3.0


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def subplots(*args, **kw):
    """``plt.subplots(*args, **kw)`` with the axes' titles at a fixed height (1.0 in axes
    coordinates, plus the usual pad), which saves a measure of each titled axes' y axis per
    draw."""
    plt = pyplot()
    with plt.rc_context({"axes.titley": 1.0}):
        return plt.subplots(*args, **kw)


#: Decades written in decimal notation on a log axis whose labelled ticks all lie here.
DECIMAL_RANGE = (1e-3, 1e4)
_SUPERSCRIPT = str.maketrans("-0123456789", "\N{SUPERSCRIPT MINUS}\N{SUPERSCRIPT ZERO}"
                             "\N{SUPERSCRIPT ONE}\N{SUPERSCRIPT TWO}\N{SUPERSCRIPT THREE}"
                             "\N{SUPERSCRIPT FOUR}\N{SUPERSCRIPT FIVE}\N{SUPERSCRIPT SIX}"
                             "\N{SUPERSCRIPT SEVEN}\N{SUPERSCRIPT EIGHT}"
                             "\N{SUPERSCRIPT NINE}")


def log_label(x: float, decimal: bool = True) -> str:
    """Plain text (no mathtext) for a log-axis tick at ``x`` = m 10^k, m in [1, 10).

    ``decimal``: ``0.001``, ``0.03``, ``2000``; else a power of ten with Unicode
    superscripts, as matplotlib's default labels look: ``10⁻⁵``, ``3×10⁻⁵``. The minus is
    the Unicode minus, as matplotlib writes it.
    """
    if x <= 0 or not math.isfinite(x):
        return f"{x:g}".replace("-", "\N{MINUS SIGN}")
    k = math.floor(math.log10(x) + 1e-9)
    m = round(x / 10.0**k, 6)
    if m >= 10:  # rounding carried into the next decade
        m, k = m / 10, k + 1
    if decimal:
        return f"{x:.6g}"
    power = "10" + str(k).translate(_SUPERSCRIPT)
    return power if m == 1 else f"{m:g}\N{MULTIPLICATION SIGN}{power}"


def _plain_log_formatter(**kw):
    from matplotlib.ticker import LogFormatter

    class PlainLogFormatter(LogFormatter):
        """matplotlib's choice of labelled log ticks (decades, and the 2, 3, 4, 6 between
        them when an axis spans about a decade or less) written by :func:`log_label`:
        decimal when every tick in view lies in :data:`DECIMAL_RANGE`, else as powers."""

        decimal = True

        def set_locs(self, locs=None):
            super().set_locs(locs)
            lo, hi = sorted(self.axis.get_view_interval())
            shown = [x for x in (locs if locs is not None else []) if lo <= x <= hi]
            self.decimal = all(DECIMAL_RANGE[0] <= x < DECIMAL_RANGE[1] for x in shown)

        def __call__(self, x, pos=None):
            return log_label(x, self.decimal) if super().__call__(x, pos) else ""

    return PlainLogFormatter(**kw)


def _minor_locator():
    import numpy as np
    from matplotlib.ticker import LogLocator

    class NarrowLogLocator(LogLocator):
        """Minor log ticks at 2 ... 9 times each power of ten, on an axis spanning at most
        MINOR_TICK_DECADES decades; none on a wider one."""

        def tick_values(self, vmin, vmax):
            lo, hi = sorted((vmin, vmax))
            if lo > 0 and math.log10(hi / lo) > MINOR_TICK_DECADES:
                return np.array([])
            return super().tick_values(vmin, vmax)

    return NarrowLogLocator(base=10.0, subs=np.arange(2.0, 10.0))


def plain_log_labels(axis, *, minor: bool = True) -> None:
    """Give a log-scaled ``axis`` (``ax.xaxis``, ``ax.yaxis``, a colorbar's ``cb.ax.yaxis``)
    plain labels on its major and minor ticks, and minor ticks only where the axis spans at
    most :data:`MINOR_TICK_DECADES` decades (``minor=False``: keep matplotlib's minor
    ticks, as on a colorbar, whose ticks are fixed when it is made)."""
    axis.set_major_formatter(_plain_log_formatter(base=10.0))
    axis.set_minor_formatter(_plain_log_formatter(base=10.0, labelOnlyBase=False))
    if minor:
        axis.set_minor_locator(_minor_locator())


def log_scale(ax, which: str = "y") -> None:
    """Log scale with plain labels on ``which`` of ``"x"``, ``"y"`` or ``"both"`` axes of
    ``ax`` (in place of ``set_xscale("log")``, ``loglog``, ``semilogx``)."""
    if which not in ("x", "y", "both"):
        raise ValueError(f"which must be 'x', 'y' or 'both', got {which!r}")
    for name in ("x", "y") if which == "both" else (which,):
        getattr(ax, f"set_{name}scale")("log")
        plain_log_labels(getattr(ax, f"{name}axis"))


def finish(fig, path, *, dpi: int, left: float, right: float, bottom: float, top: float,
           wspace: float = 0.0, hspace: float = 0.0) -> None:
    """Lay ``fig`` out with fixed margins, save it to ``path`` at ``dpi`` and close it.

    ``left``, ``right``, ``bottom``, ``top``: the space (inches) between the figure's edges
    and its grid of axes, for tick labels, axis labels and titles; ``wspace``, ``hspace``:
    the gaps (inches) between columns and rows of the grid. A figure W x H inches with
    ncols columns gets ``subplots_adjust(left=left / W, right=1 - right / W,
    wspace=wspace / a)``, a = (W - left - right - (ncols - 1) wspace) / ncols the width of
    one axis, and the same for the rows.
    """
    w, h = fig.get_size_inches()
    spec = fig.axes[0].get_subplotspec().get_topmost_subplotspec()  # above a colorbar's split
    nrows, ncols = spec.get_gridspec().get_geometry()
    aw = (w - left - right - (ncols - 1) * wspace) / ncols
    ah = (h - bottom - top - (nrows - 1) * hspace) / nrows
    if aw <= 0 or ah <= 0:
        raise ValueError(f"margins leave no room for the axes of a {w:g} x {h:g} in figure")
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h,
                        top=1.0 - top / h, wspace=wspace / aw, hspace=hspace / ah)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
