"""Small plots for the viewer's panel: a curve drawn once, a cursor drawn per frame.

The curve (matplotlib, Agg) is rendered once into an RGB array; moving the
cursor then only paints one column of pixels into a copy of that array, so
that the panel's marker can follow a slider at every event without another
figure.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = ["CurvePlot", "curve_plot"]

CURSOR = np.array([214, 39, 40], dtype=np.uint8)  # matplotlib's tab:red
WIDTH_IN, HEIGHT_IN, DPI = 3.3, 1.45, 90  # 297 x 130 px: fits the panel's width


@dataclass(frozen=True, eq=False)
class CurvePlot:
    """A rendered curve and the pixel columns of its x axis.

    Attributes:
        base: (H, W, 3) uint8 image of the curve without a cursor.
        x_range: (x0, x1) the data interval of the plot's x axis.
        px_range: (c0, c1) the pixel columns of x0 and x1.
        rows: (r0, r1) the pixel rows the axes span (top, bottom).
        y: the curve's y values (for tests and read-outs).
    """

    base: np.ndarray
    x_range: tuple[float, float]
    px_range: tuple[float, float]
    rows: tuple[int, int]
    y: np.ndarray = field(repr=False)

    def column(self, x: float) -> int:
        """The pixel column of data coordinate x, clamped to the axes."""
        (x0, x1), (c0, c1) = self.x_range, self.px_range
        c = c0 + (float(x) - x0) / (x1 - x0) * (c1 - c0) if x1 != x0 else c0
        return round(min(max(c, min(c0, c1)), max(c0, c1)))

    def with_cursor(self, x: float) -> np.ndarray:
        """(H, W, 3) uint8: the curve with a red vertical cursor at data coordinate x."""
        img = self.base.copy()
        c = self.column(x)
        r0, r1 = self.rows
        img[r0:r1, max(c - 1, 0) : c + 1] = CURSOR
        return img


# a curve of more points than this is drawn as its envelope over as many x intervals: each
# is a small fraction of a pixel wide, so the image is the same, and matplotlib does not
# hold several copies of a million-point run (about 260 bytes a point)
ENVELOPE_BINS = 2048


def _envelope(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) to draw for the curve Y(X): the curve itself when short (or its x not sorted
    and finite), else, of each of ENVELOPE_BINS x intervals, the points of lowest and
    highest y in their order: a subsequence of the curve that looks the same at a
    fraction of a pixel per interval. An interval all NaN stays a gap."""
    if X.shape != Y.shape or X.ndim != 1 or X.size <= 2 * ENVELOPE_BINS:
        return X, Y
    if not (np.all(np.isfinite(X)) and np.all(X[1:] >= X[:-1])):
        return X, Y
    edges = np.searchsorted(X, np.linspace(X[0], X[-1], ENVELOPE_BINS + 1)[1:-1])
    starts = np.unique(np.concatenate([[0], edges]))
    starts = starts[starts < X.size]
    counts = np.diff(np.append(starts, X.size))
    picks = []
    for reduce in (np.fmin, np.fmax):  # NaN only where a whole interval is NaN
        best = reduce.reduceat(Y, starts)
        hits = np.flatnonzero(np.repeat(best, counts) == Y)
        first = np.searchsorted(hits, starts)  # the first hit at or after each start
        ok = first < hits.size
        k = np.where(ok, hits[np.minimum(first, hits.size - 1)], starts)
        picks.append(np.where(ok & (k < starts + counts), k, starts))  # all NaN: a gap
    a, b = picks
    idx = np.column_stack([np.minimum(a, b), np.maximum(a, b)]).reshape(-1)
    return X[idx], Y[idx]


def curve_plot(x: npt.ArrayLike, y: npt.ArrayLike, xlabel: str, ylabel: str = "w") -> CurvePlot:
    """Render y(x) (NaN gaps allowed) as a small image with its axis mapping."""
    from matplotlib.figure import Figure

    X = np.asarray(x, dtype=float)
    Y = np.asarray(y, dtype=float)
    fig = Figure(figsize=(WIDTH_IN, HEIGHT_IN), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    ax.plot(*_envelope(X, Y), color="tab:blue", lw=1.2)
    finite = np.isfinite(X)
    lo, hi = (float(X[finite].min()), float(X[finite].max())) if finite.any() else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    ax.set_xlim(lo, hi)
    ax.set_xlabel(xlabel, fontsize=7, labelpad=1)
    ax.set_ylabel(ylabel, fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6, pad=1)
    ax.grid(True, lw=0.3, color="0.85")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")  # draws the layout, so the transform below is final
    import matplotlib.image

    rgba = matplotlib.image.imread(io.BytesIO(buf.getvalue()))
    img = (rgba[:, :, :3] * 255).round().astype(np.uint8)
    height = img.shape[0]
    (c0, _), (c1, _) = ax.transData.transform([(lo, 0.0), (hi, 0.0)])
    bbox = ax.get_window_extent()
    rows = (round(height - bbox.y1) + 1, round(height - bbox.y0) - 1)
    return CurvePlot(img, (lo, hi), (float(c0), float(c1)), rows, Y)
