"""Draw the keypoint-score histogram with the fitted thresholds (the paper's Fig. 3).

    python tools/analysis/score_histogram.py ann.pkl --out hist.png

Counts over [0, 1], "N points from M videos" in the title, one vertical line
and label per method's threshold, and the fitted mixture densities (scaled to
counts) overlaid. Thresholds are fitted here, or read with ``--thresholds``
from a file that ``fit_threshold.py`` wrote.
"""
import argparse
import os.path as osp
import sys

import numpy as np

from lowlight_mm.fileio import atomic_path
from lowlight_mm.thresholds import (METHODS, ThresholdError, component_pdfs, fit_threshold,
                                    load_keypoint_scores, load_thresholds, prepare_scores)
from lowlight_mm.utils.cli import CLIError, cli_main

COLORS = dict(otsu='tab:red', gmm='tab:green', wmm='tab:purple')
LABELS = dict(otsu='Otsu', gmm='GMM', wmm='WMM')


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('inputs', nargs='+', metavar='INPUT',
                        help='score files: .pkl, .json, .npy, or an MMPose JSON folder')
    parser.add_argument('--out', required=True, help='the image to write (.png, .pdf, .svg)')
    parser.add_argument('--methods', nargs='+', choices=sorted(METHODS),
                        default=['otsu', 'gmm', 'wmm'], help='thresholds to draw')
    parser.add_argument('--thresholds', help='read fitted results from this JSON file '
                        'instead of fitting')
    parser.add_argument('--bins', type=int, default=100, help='bars on [0, 1] (default: 100)')
    parser.add_argument('--log', action='store_true', help='logarithmic count axis')
    parser.add_argument('--dpi', type=int, default=150)
    parser.add_argument('--nan-policy', choices=['raise', 'omit'], default='raise',
                        help='what to do with NaN/inf or out-of-range scores: stop (raise, '
                        'the default) or drop them (the title counts what is drawn)')
    parser.add_argument('--keep-padding', action='store_true',
                        help='keep all-zero person-frames of MMAction2 pickles')
    parser.add_argument('--all-joints', action='store_true',
                        help='keep every joint of wider layouts (default: COCO-17 only)')
    return parser.parse_args(argv)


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


@cli_main
def main(argv=None):
    """Entry point: 0 ok, 2 (one stderr line) on bad input, NaN scores included."""
    args = parse_args(argv)
    data = load_keypoint_scores(args.inputs, skip_padding=not args.keep_padding,
                                coco17=not args.all_joints, progress=True,
                                nan_policy=args.nan_policy)
    if args.thresholds:
        fitted = load_thresholds(args.thresholds)
        missing = [m for m in args.methods if m not in fitted]
        if missing:
            raise ThresholdError(f'{args.thresholds}: no results for {missing}')
        results = {m: fitted[m] for m in args.methods}
    else:
        results = {m: fit_threshold(data.scores, m) for m in args.methods}
    fig = draw_histogram(data.scores, results, data.n_videos, args.bins, args.log)
    try:
        save_figure(fig, args.out, args.dpi)
    except (OSError, ValueError) as e:
        raise CLIError(f'{args.out}: cannot write: {e}') from None
    omitted = f'; {data.n_invalid} invalid omitted' if data.n_invalid else ''
    print(f'{title_text(data.n, data.n_videos)}{omitted}; wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
