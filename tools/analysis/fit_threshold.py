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
import time

from lowlight_mm.thresholds import (METHODS, fit_threshold, load_keypoint_scores,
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


def _params_text(r):
    p = r.params
    if r.method == 'wmm':
        parts = ('w', 'weights'), ('alpha', 'scales'), ('beta', 'shapes')
    else:
        parts = ('w', 'weights'), ('mu', 'means'), ('sd', 'stds')
    return '  '.join(f'{k}=({p[key][0]:.4f}, {p[key][1]:.4f})' for k, key in parts)


def format_table(results):
    """The printed table: one row per method."""
    rows = [f"{'method':<6} {'threshold':>9} {'bimodal':>7} {'converged':>9} "
            f"{'log-lik':>14}  parameters (low, high)"]
    for m, r in results.items():
        t = f'{r.threshold:.4f}' if r.found else 'none'
        ll = '-' if r.log_likelihood is None else f'{r.log_likelihood:.6g}'
        rows.append(f'{m:<6} {t:>9} {str(r.bimodal):>7} {str(r.converged):>9} '
                    f'{ll:>14}  {_params_text(r)}')
        if r.message:
            rows.append(f'       note: {r.message}')
    return '\n'.join(rows)


def summary_line(data, n_inputs):
    """'N keypoint scores from M videos (k input(s)); j invalid omitted'."""
    videos = f' from {data.n_videos} videos' if data.n_videos is not None else ''
    omitted = f'; {data.n_invalid} invalid omitted' if data.n_invalid else ''
    return f'{data.n} keypoint scores{videos} ({n_inputs} input(s)){omitted}'


@cli_main
def main(argv=None):
    """Entry point: 0 ok, 2 (one stderr line) on bad input, NaN scores included."""
    args = parse_args(argv)
    data = load_keypoint_scores(args.inputs, skip_padding=not args.keep_padding,
                                coco17=not args.all_joints, progress=True,
                                nan_policy=args.nan_policy)
    data.require_scores('' if args.keep_padding else
                        'scores of 0 (padded persons) are skipped; --keep-padding keeps them')
    results = {}
    for m in args.methods:
        t0 = time.perf_counter()
        results[m] = fit_threshold(data.scores, m, bins=args.bins)
        results[m].diagnostics['seconds'] = round(time.perf_counter() - t0, 4)
    print(summary_line(data, len(args.inputs)))
    print(format_table(results))
    if args.out:
        try:
            save_thresholds(args.out, results, args.inputs, data.n_videos)
        except OSError as e:
            raise CLIError(f'{args.out}: cannot write: {e}') from None
        print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
