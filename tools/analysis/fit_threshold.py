"""Fit keypoint-confidence thresholds (Otsu, GMM, WMM) to a dataset's scores.

    python tools/analysis/fit_threshold.py ann.pkl alphapose-results.json \\
        --methods otsu gmm wmm --out thresholds.json

Inputs are MMAction2 skeleton pickles, AlphaPose / MMPose result files, MMPose
``--dump`` pickles or ``.npy`` arrays (see
:func:`lowlight_mm.thresholds.load_keypoint_scores`). Prints one table row per
method and writes the results atomically; ``KeypointScoreFilter`` reads them
with ``threshold=dict(file='thresholds.json', method='otsu')``.
"""
import argparse
import sys

from lowlight_mm.thresholds import (METHODS, fit_methods, load_keypoint_scores, results_table,
                                    save_thresholds)
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('inputs', nargs='+', metavar='INPUT',
                        help='score files: .pkl, .json, .npy, or an MMPose JSON folder')
    parser.add_argument('--methods', nargs='+', choices=sorted(METHODS),
                        default=['otsu', 'gmm', 'wmm'], help='methods to fit')
    parser.add_argument('--out', help='write the results to this JSON file')
    parser.add_argument('--bins', type=int, default=4096,
                        help='histogram bins on [0, 1] (default: 4096)')
    parser.add_argument('--nan-policy', choices=['raise', 'omit'], default='raise',
                        help='what to do with NaN/inf or out-of-range scores, in every '
                        'input format: stop (raise, the default) or drop and count them')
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
    data.require_scores('' if args.keep_padding else
                        'scores of 0 (padded persons) are skipped; --keep-padding keeps them')
    results = fit_methods(data.scores, args.methods, bins=args.bins)
    print(data.summary_line())
    print(results_table(results))
    if args.out:
        try:
            save_thresholds(args.out, results, args.inputs, data.n_videos)
        except OSError as e:
            raise CLIError(f'{args.out}: cannot write: {e}') from None
        print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
