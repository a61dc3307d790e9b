"""Draw the keypoint-score histogram with the fitted thresholds (the paper's Fig. 3).

    python tools/analysis/score_histogram.py ann.pkl --out hist.png

Counts over [0, 1], "N points from M videos" in the title, one vertical line
and label per method's threshold, and the fitted mixture densities (scaled to
counts) overlaid. Thresholds are fitted here, or read with ``--thresholds``
from a file that ``fit_threshold.py`` wrote. The figure is
:mod:`lowlight_mm.thresholds.figure`'s.
"""
import argparse
import sys

from lowlight_mm.thresholds import METHODS, load_keypoint_scores
from lowlight_mm.thresholds.figure import draw_histogram, fitted_results, save_figure, title_text
from lowlight_mm.utils.cli import CLIError, cli_main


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


@cli_main
def main(argv=None):
    """Entry point: 0 ok, 2 (one stderr line) on bad input, NaN scores included."""
    args = parse_args(argv)
    data = load_keypoint_scores(args.inputs, skip_padding=not args.keep_padding,
                                coco17=not args.all_joints, progress=True,
                                nan_policy=args.nan_policy)
    results = fitted_results(data.scores, args.methods, args.thresholds)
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
