"""The keypoint-score histogram with the fitted thresholds (the paper's Fig. 3).

Counts over [0, 1], "N points from M videos" in the title, one vertical line
and label per method's threshold, and the fitted mixture densities (scaled to
counts) overlaid. ``tools/analysis/score_histogram.py`` is its command line.
matplotlib is imported when drawing (no pyplot: no global state).
"""
import os.path as osp

import numpy as np

from ..fileio import atomic_path
from .api import fit_threshold, load_thresholds
from .common import ThresholdError, prepare_scores
from .mixtures import component_pdfs

__all__ = ['COLORS', 'LABELS', 'fitted_results', 'title_text', 'draw_histogram', 'save_figure']

COLORS = dict(otsu='tab:red', gmm='tab:green', wmm='tab:purple')
LABELS = dict(otsu='Otsu', gmm='GMM', wmm='WMM')



def fitted_results(scores, methods, thresholds_file=None):
    """Each method's threshold: fitted on ``scores``, or read from a thresholds file.

    Args:
        scores (np.ndarray): (N,) keypoint scores in [0, 1].
        methods (Sequence[str]): method names (:data:`~.api.METHODS`).
        thresholds_file (str, optional): a file ``fit_threshold.py`` wrote;
            its results are used instead of fitting.

    Returns:
        dict[str, ThresholdResult]: method -> result, in ``methods``' order.

    Raises:
        ThresholdError: the file lacks a method's result.
    """
    if thresholds_file is None:
        return {m: fit_threshold(scores, m) for m in methods}
    fitted = load_thresholds(thresholds_file)
    missing = [m for m in methods if m not in fitted]
    if missing:
        raise ThresholdError(f'{thresholds_file}: no results for {missing}')
    return {m: fitted[m] for m in methods}


def title_text(n_points, n_videos):
    """'N points from M videos' (or 'N points' when the inputs cannot tell)."""
    points = f'{n_points:,} point{"s" if n_points != 1 else ""}'
    if n_videos is None:
        return points
    return f'{points} from {n_videos:,} video{"s" if n_videos != 1 else ""}'


def draw_histogram(scores, results, n_videos=None, bins=100, log=False):
    """The figure.

    Args:
        scores (np.ndarray): (N,) scores in [0, 1]; a NaN or out-of-range
            one is an error, so the title counts every score drawn.
        results (dict[str, ThresholdResult]): method -> fitted result.
        n_videos (int | None): for the title.
        bins (int): bars on [0, 1].
        log (bool): logarithmic count axis.

    Returns:
        matplotlib.figure.Figure: with one axes; each threshold line and each
        density curve carries a ``label`` naming its method.
    """
    from matplotlib.figure import Figure  # no pyplot: no global state, Agg canvas
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    # Checked, not filtered: np.histogram would drop them without a word.
    scores = prepare_scores(np.asarray(scores, dtype=np.float64), nan_policy='raise')
    fig = Figure(figsize=(7, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    counts, edges = np.histogram(scores, bins=bins, range=(0.0, 1.0))
    ax.bar(edges[:-1], counts, width=np.diff(edges), align='edge', color='tab:blue',
           alpha=0.55, edgecolor='none', label='scores')
    width = 1.0 / bins
    s = np.linspace(1e-4, 1.0, 1000)
    top = counts.max() if counts.size else 1
    for i, (m, r) in enumerate(results.items()):
        color, name = COLORS.get(m, 'k'), LABELS.get(m, m)
        pdfs = component_pdfs(r, s)
        if pdfs is not None:
            # Densities -> expected counts per bar.
            scale = r.n * width
            ax.plot(s, scale * pdfs.sum(0), color=color, lw=1.6, label=f'{name} fit')
            for comp in pdfs:
                ax.plot(s, scale * comp, color=color, lw=0.8, ls=':')
        if r.found:
            ax.axvline(r.threshold, color=color, ls='--', lw=1.2,
                       label=f'{name} T = {r.threshold:.3f}')
            # One label a row, from the top down: 8 % of the axis height a row.
            y = top * 2.5 * (top * 6) ** (-0.08 * i) if log else top * (0.95 - 0.08 * i)
            ax.text(r.threshold, y, f' {name} {r.threshold:.3f}',
                    color=color, fontsize=9, va='top')
    ax.set_xlim(0, 1)
    if log:
        ax.set_yscale('log')
        # From below one count to above the tallest bar: the fitted densities'
        # tails reach 1e-300, and an axis down there flattens every bar.
        ax.set_ylim(0.5, top * 3)
    else:
        ax.set_ylim(0, top * 1.08)
    ax.set_xlabel('keypoint confidence')
    ax.set_ylabel('count')
    ax.set_title(title_text(scores.size, n_videos))
    # Outside the axes: inside, it covered the threshold labels at the top.
    ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    return fig


def save_figure(fig, path, dpi=150):
    """Write the figure atomically (a temporary file in the same folder, then a rename)."""
    ext = osp.splitext(path)[1] or '.png'
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=ext.lstrip('.'))
