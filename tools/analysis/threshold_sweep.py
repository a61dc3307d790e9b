"""Table 1 in one command: per pose model, choose the threshold method on validation.

    python tools/analysis/threshold_sweep.py \\
        --model M_b data/skeleton/arid5_mb.pkl:val1 data/skeleton/arid5_mb.pkl:test1 \\
        --model M_a data/skeleton/arid5_ma.pkl:val1 data/skeleton/arid5_ma.pkl:test1 \\
        --config configs/action/stgcn_ntu60-xsub-keypoint-2d_arid5.py \\
        --checkpoint stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d_20221129-484a394a.pth \\
        --methods none otsu gmm wmm 0.3 --out-dir work_dirs/table1

For each model, every method's threshold is fitted on the validation clips'
keypoint scores, each is evaluated on the validation clips through the run of
``tools/test.py`` (:func:`lowlight_mm.evaluation.run_test.run_test`), the best
is evaluated once on the test clips. An annotation argument is a pickle, or
``pickle:split`` for one of its splits. Writes ``table1.md``, ``table1.csv``,
``table1.json``, ``<model>_thresholds.json`` (the fits) and
``<model>_test_preds.pkl`` (the chosen row's predictions, for
``compare_pipelines.py``) into ``--out-dir``; a second run reuses every row in
``--out-dir/cache``. The JSON keys are documented in docs/evaluation.md.
"""
import argparse
import os.path as osp

from lowlight_mm.evaluation.sweep import (ModelSpec, format_markdown, parse_ann_spec,
                                          parse_methods, run_sweep, write_tables)
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    from mmengine.config import DictAction
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--model', nargs=3, action='append', required=True,
                   metavar=('NAME', 'VAL_PKL', 'TEST_PKL'),
                   help='a pose model: its name, validation and test annotations '
                        '(PKL or PKL:SPLIT); repeat for each model')
    p.add_argument('--config', required=True, help='the action config')
    p.add_argument('--checkpoint', required=True, help='the action checkpoint')
    p.add_argument('--methods', nargs='+', default=['none', 'otsu', 'gmm', 'wmm'],
                   help='otsu, gmm, wmm, none (no filter) and fixed thresholds in [0, 1] '
                        '(default: none otsu gmm wmm)')
    p.add_argument('--out-dir', required=True, help='where tables, fits, dumps, cache go')
    p.add_argument('--metric', default='acc/top1',
                   help='the metrics key that ranks methods (default acc/top1)')
    p.add_argument('--bins', type=int, help='histogram bins of the threshold fits')
    p.add_argument('--cfg-options', nargs='+', action=DictAction, default={},
                   help='extra config overrides for every run (mmengine DictAction)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    """Entry point; 0 ok, 2 bad input."""
    args = parse_args(argv)
    for path, what in ((args.config, '--config'), (args.checkpoint, '--checkpoint')):
        if not osp.isfile(path):
            raise CLIError(f'{what} {path}: no such file')
    methods = parse_methods(args.methods)
    models = [ModelSpec(name, parse_ann_spec(val), parse_ann_spec(test))
              for name, val, test in args.model]
    import lowlight_mm  # noqa: F401  (compat and registration before any Runner)
    doc = run_sweep(models, args.config, args.checkpoint, methods, args.out_dir,
                    cfg_options=args.cfg_options, metric=args.metric,
                    fit_options=dict(bins=args.bins) if args.bins else None,
                    progress=not args.no_progress)
    paths = write_tables(doc, args.out_dir)
    print(format_markdown(doc))
    print('wrote ' + ', '.join(paths.values()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
