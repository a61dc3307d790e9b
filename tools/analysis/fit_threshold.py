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

from lowlight_mm.thresholds import (METHODS, ThresholdError, fit_threshold,
                                    load_keypoint_scores, save_thresholds)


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
                        help='what to do with NaN/inf scores (default: raise)')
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


def main(argv=None):
    args = parse_args(argv)
    try:
        data = load_keypoint_scores(args.inputs, skip_padding=not args.keep_padding,
                                    coco17=not args.all_joints, progress=True)
        results = {}
        for m in args.methods:
            t0 = time.perf_counter()
            results[m] = fit_threshold(data.scores, m, bins=args.bins,
                                       nan_policy=args.nan_policy)
            results[m].diagnostics['seconds'] = round(time.perf_counter() - t0, 4)
    except ThresholdError as e:
        print(f'error: {e}', file=sys.stderr)
        return 1
    videos = f' from {data.n_videos} videos' if data.n_videos is not None else ''
    print(f'{data.n} keypoint scores{videos} ({len(args.inputs)} input(s))')
    print(format_table(results))
    if args.out:
        try:
            save_thresholds(args.out, results, args.inputs, data.n_videos)
        except OSError as e:
            print(f'error: cannot write {args.out}: {e}', file=sys.stderr)
            return 1
        print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
