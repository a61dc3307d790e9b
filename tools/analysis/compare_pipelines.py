"""Fig. 4 and Sec. 4.4: two pipelines' predictions on the same clips, compared.

    python tools/analysis/compare_pipelines.py mb_test_preds.pkl ma_test_preds.pkl \\
        --names M_b M_a --out-dir work_dirs/compare

The inputs are ``tools/test.py --dump`` pickles (or ``threshold_sweep.py``'s
``<model>_test_preds.pkl``) on the same clips, paired by ``frame_dir``.
Writes into ``--out-dir``: ``confusion.png`` (both confusion matrices side by
side, row-normalised, percent), ``compare.json`` (accuracies, the difference
second - first with a seeded 95% paired bootstrap interval, McNemar's exact
test, a per-class breakdown; keys in docs/evaluation.md) and ``compare.md``.
"""
import argparse
import os.path as osp

from lowlight_mm.evaluation.significance import (align_predictions, compare_predictions,
                                                 format_summary, load_predictions)
from lowlight_mm.fileio import atomic_dump_json, atomic_write_text
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('first', help='prediction dump of the first pipeline (e.g. M_b)')
    p.add_argument('second', help='prediction dump of the second pipeline (e.g. M_a)')
    p.add_argument('--names', nargs=2, default=['A', 'B'], metavar=('FIRST', 'SECOND'),
                   help='the pipelines\' names (default A B)')
    p.add_argument('--out-dir', required=True, help='where the PNG, JSON and markdown go')
    p.add_argument('--classes', nargs='+',
                   help='class names in label order (default: ARID-5\'s for 5 classes, '
                        'else 0..K-1)')
    p.add_argument('--n-boot', type=int, default=10000, help='bootstrap resamples (10000)')
    p.add_argument('--seed', type=int, default=0, help='bootstrap seed (0)')
    p.add_argument('--level', type=float, default=0.95, help='interval coverage (0.95)')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    """Entry point; 0 ok, 2 bad input (unreadable dumps, different clips)."""
    args = parse_args(argv)
    if args.names[0] == args.names[1]:
        raise CLIError(f'--names: give the two pipelines different names, got {args.names}')
    if args.n_boot < 1 or not 0 < args.level < 1:
        raise CLIError('--n-boot must be >= 1 and --level in (0, 1)')
    a = load_predictions(args.first)
    b = load_predictions(args.second)
    b = align_predictions(a, b, args.first, args.second)
    classes = args.classes
    if classes is None and a['score'].shape[1] == 5:
        from lowlight_mm.datasets.arid import ARID5_NAMES
        classes = list(ARID5_NAMES)
    doc = compare_predictions(a, b, names=args.names, classes=classes, n_boot=args.n_boot,
                              seed=args.seed, level=args.level)
    doc['inputs'] = {args.names[0]: args.first, args.names[1]: args.second}

    from lowlight_mm.evaluation.confusion import plot_confusions
    na, nb = args.names
    fig = plot_confusions([doc['confusion'][na], doc['confusion'][nb]], doc['classes'],
                          osp.join(args.out_dir, 'confusion.png'), titles=[na, nb])
    doc['figure'] = fig
    atomic_dump_json(doc, osp.join(args.out_dir, 'compare.json'), indent=2)
    summary = format_summary(doc)
    atomic_write_text(osp.join(args.out_dir, 'compare.md'), summary)
    print(summary)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
