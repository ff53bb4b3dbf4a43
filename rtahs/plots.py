"""Figure helpers shared by the procedures: time series with zooms, and line charts.

Headless (Agg), deterministic (no timestamps in the PNG metadata), one function per kind of
figure; the procedures decide what to plot. Each figure function takes the PNG's path first and
returns it. Called plainly it draws at once; inside ``drawn_by(executor)`` it queues the drawing
on the executor's workers and returns the path at once, so that a report's figures are drawn in
parallel while its tables are built (the caller asks ``FigureQueue.first_error`` before it uses a PNG).
"""

from __future__ import annotations

import functools
import io
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rtahs.results.atomic import write_bytes

if TYPE_CHECKING:
    from matplotlib.axes import Axes

PNG_METADATA = {"Software": None}
DPI = 110  # dots per inch at which a figure is shown
PIXEL_DENSITY = 2  # PNGs hold twice the dots they are shown at: sharp on a high-DPI screen (the report sets the width)
STYLES = ({"color": "black", "lw": 1.0}, {"color": "tab:red", "lw": 1.0, "ls": "--"}, {"color": "tab:blue", "lw": 1.0, "ls": ":"},
          {"color": "tab:green", "lw": 1.0, "ls": "-."}, {"color": "tab:orange", "lw": 1.0}, {"color": "tab:purple", "lw": 1.0, "ls": "--"})


def _pyplot():
    """matplotlib's pyplot on the headless Agg backend, imported on first use (it costs ~0.5 s at
    start-up, which every `rtahs validate` and every campaign worker would otherwise pay)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _envelope(t: np.ndarray, y: np.ndarray, buckets: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """A long record reduced to each bucket's minimum and maximum, in time order: the same picture
    (a 900-pixel axis cannot show 30 000 samples) for a fraction of the drawing time."""
    if y.size <= 2 * buckets:
        return t, y
    edges = np.linspace(0, y.size, buckets + 1).astype(int)
    at_low = np.array([a + np.argmin(y[a:b]) for a, b in zip(edges[:-1], edges[1:])])
    at_high = np.array([a + np.argmax(y[a:b]) for a, b in zip(edges[:-1], edges[1:])])
    first_low = at_low <= at_high
    index = np.where(first_low[:, None], np.stack([at_low, at_high], 1), np.stack([at_high, at_low], 1)).ravel()
    return t[index], y[index]


_DRAWERS: dict[str, Callable[..., Path]] = {}  # figure kind -> its drawing function, looked up by name in a worker


class FigureQueue:
    """The figures queued on an executor's workers inside one ``drawn_by`` block.

    A figure whose worker died (the pool broke: the OOM killer, a crash in a library) is drawn
    again in this process when ``first_error`` asks for it, as are the figures queued after the
    pool broke: the same bytes, only later. A crash that repeats takes this process down then,
    as it would have drawn with ``--jobs 1``.
    """

    def __init__(self, executor: Executor) -> None:
        self.executor = executor
        self.queued: list[tuple[Future | None, str, Path, tuple, dict]] = []  # None: the pool was broken already

    def submit(self, kind: str, path: Path, args: tuple, kwargs: dict) -> Path:
        try:
            future: Future | None = self.executor.submit(_draw, kind, path, args, kwargs)
        except BrokenProcessPool:
            future = None
        self.queued.append((future, kind, path, args, kwargs))
        return path

    def first_error(self) -> BaseException | None:
        """Wait for every figure queued here (drawing here those a dead worker left); the first
        exception a drawing raised, or None."""
        first = None
        for future, kind, path, args, kwargs in self.queued:
            error = BrokenProcessPool() if future is None else future.exception()
            if isinstance(error, BrokenProcessPool):
                try:
                    _draw(kind, path, args, kwargs)
                    error = None
                except Exception as exc:
                    error = exc
            if first is None:
                first = error
        return first


_queue: FigureQueue | None = None


@contextmanager
def drawn_by(executor: Executor) -> Iterator[FigureQueue]:
    """Within the block, figure functions queue their drawing on ``executor`` (see the module docstring)."""
    global _queue
    previous, _queue = _queue, FigureQueue(executor)
    try:
        yield _queue
    finally:
        _queue = previous


def _figure(draw: Callable[..., Path]) -> Callable[..., Path]:
    """Register ``draw(path, ...)`` as a kind of figure: drawn now, or queued inside ``drawn_by``."""
    _DRAWERS[draw.__name__] = draw

    @functools.wraps(draw)
    def figure(path: Path, *args, **kwargs) -> Path:
        if _queue is None:
            return _draw(draw.__name__, path, args, kwargs)
        return _queue.submit(draw.__name__, path, args, kwargs)

    return figure


def _draw(kind: str, path: Path, args: tuple, kwargs: dict) -> Path:
    """Draw a figure of ``kind`` (here, or queued in a worker): always through the registry."""
    return _DRAWERS[kind](path, *args, **kwargs)


def preload() -> None:
    """Import the plotting library now (idle time), not when the first figure is due."""
    _pyplot()


def _panel_letter(ax: Axes, k: int, n_panels: int) -> None:
    """(a), (b), ... on the panels of a figure that has more than one."""
    if n_panels > 1:
        ax.set_title(f"({chr(97 + k)})", fontsize=9, loc="left")


def save(fig, path: Path) -> Path:
    """Render to memory, then write atomically: a report folder never holds half a PNG."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI * PIXEL_DENSITY, metadata=PNG_METADATA)
    _pyplot().close(fig)
    write_bytes(path, buffer.getvalue())
    return path


@_figure
def timeseries_with_zooms(path: Path, time_s: np.ndarray, series: Mapping[str, np.ndarray], zooms: Sequence[tuple[float, float]],
                          title: str, ylabel: str, envelope_s: float | None = None) -> Path:
    """Panel (a): the whole record; panels (b), (c)...: the zoom windows (thesis Figs 3.1, 3.4, 3.5).

    ``envelope_s``: panel (a) shows each series' upper and lower envelope over windows of that
    length instead of every sample (a 60 s record of a 3 Hz decay would be a solid band)."""
    plt = _pyplot()
    n = 1 + len(zooms)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n), squeeze=False)
    windows = [(float(time_s[0]), float(time_s[-1]))] + list(zooms)
    for k, (ax, (t0, t1)) in enumerate(zip(axes[:, 0], windows)):
        sel = (time_s >= t0) & (time_s <= t1)
        for (label, values), style in zip(series.items(), STYLES):
            if k == 0 and envelope_s is not None:
                _plot_envelope(ax, time_s[sel], np.asarray(values)[sel], envelope_s, label, style)
            else:
                ax.plot(*_envelope(time_s[sel], np.asarray(values)[sel]), label=label, **style)
        ax.set_xlim(t0, t1)
        ax.set_ylabel(ylabel)
        what = f", envelope over {envelope_s:g} s windows" if k == 0 and envelope_s is not None else ""
        ax.set_title(f"({chr(97 + k)}) {t0:.4g} s to {t1:.4g} s{what}", fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path)


def _plot_envelope(ax: Axes, t: np.ndarray, y: np.ndarray, window_s: float, label: str, style: Mapping) -> None:
    """The upper and lower envelope of ``y``: its maximum and minimum over windows of ``window_s``."""
    dt = float(t[1] - t[0]) if t.size > 1 else window_s
    per = max(1, int(round(window_s / dt)))
    n = y.size // per
    if n < 2:
        ax.plot(t, y, label=label, **style)
        return
    blocks = y[: n * per].reshape(n, per)
    centres = t[: n * per].reshape(n, per).mean(axis=1)
    ax.plot(centres, blocks.max(axis=1), label=label, **style)
    ax.plot(centres, blocks.min(axis=1), **style)


@_figure
def line_panels(path: Path, panels: Sequence[tuple[str, Mapping[str, tuple[np.ndarray, np.ndarray]]]], xlabel: str, title: str,
                markers: bool = False, styles: Sequence[Mapping] = STYLES, y_from_zero: bool = False,
                bands: Sequence[tuple[float, float, str]] = ()) -> Path:
    """Stacked panels of labelled (x, y) lines; ``panels`` = [(ylabel, {label: (x, y)})], drawn in
    ``styles`` order (matplotlib keyword sets; a style's own ``marker`` wins over ``markers``);
    ``y_from_zero``: every y axis starts at 0 (where the ratio between lines is the point);
    ``bands``: shaded x ranges (x0, x1, label) on every panel (the thesis's lock-in range)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.5, 2.8 * len(panels)), squeeze=False)  # the legend is beside the axes
    for k, (ax, (ylabel, lines)) in enumerate(zip(axes[:, 0], panels)):
        for x0, x1, label in bands:
            ax.axvspan(x0, x1, color="0.85", zorder=0, label=label)
        for (label, (x, y)), style in zip(lines.items(), styles):
            ax.plot(x, y, label=label, **({"marker": "o" if markers else None, "ms": 4} | dict(style)))
        ax.set_ylabel(ylabel)
        if y_from_zero:
            ax.set_ylim(bottom=0.0)
        _panel_letter(ax, k, len(panels))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the axes: never over a line
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path)


@_figure
def scatter_with_identity(path: Path, x: np.ndarray, y: np.ndarray, xlabel: str, ylabel: str, title: str, limit: float) -> Path:
    """Points against the 1:1 line (thesis Fig 4.4)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, limit], [0, limit], color="gray", lw=1, ls="--", label="1:1")
    ax.scatter(x, y, s=14, color="black", label="runs")
    ax.set_xlim(0, limit)
    ax.set_ylim(0, limit)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path)


@_figure
def histograms(path: Path, panels: Sequence[tuple[str, Mapping[str, np.ndarray]]], title: str, marker: float | None = None) -> Path:
    """Stacked log-count histograms; ``panels`` = [(xlabel, {label: values})], ``marker`` a vertical line."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.6 * len(panels)), squeeze=False)
    for k, (ax, (xlabel, series)) in enumerate(zip(axes[:, 0], panels)):
        floor = 0.1  # us: logarithmic bins show the typical tick and the rare stall on one axis
        top = max(float(np.max(values)) for values in series.values()) if series else 1.0
        bins = np.logspace(np.log10(floor), np.log10(max(top, 10 * floor)), 80)
        for (label, values), style in zip(series.items(), STYLES):
            ax.hist(np.clip(values, floor, None), bins=bins, histtype="step", color=style["color"], label=label, log=True)
        ax.set_xscale("log")
        if marker is not None:
            ax.axvline(marker, color="gray", ls="--", lw=1, label=f"{marker:g}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("ticks")
        _panel_letter(ax, k, len(panels))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path)
