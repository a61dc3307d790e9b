"""Collect the metrics JSONs of many tools/test.py runs into one sorted table.

    python tools/analysis/leaderboard.py work_dirs/*/ 'runs/**/metrics*.json' \\
        --sort AP --out leaderboard.md --out leaderboard.csv

A row per (run, dataset): config, checkpoint (name and sha8), dataset, every
metric, date; a missing metric is an empty cell, never a zero. Without
--out the markdown table goes to stdout. A corrupt JSON is named on stderr
and skipped; the exit code is then 3 (partial).
"""
import argparse
import os.path as osp
import sys

from lowlight_mm.evaluation.leaderboard import FORMATS, collect, sort_rows
from lowlight_mm.fileio import atomic_write_text
from lowlight_mm.utils.cli import EXIT_PARTIAL, CLIError, cli_main, report


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='\n'.join(__doc__.splitlines()[1:]))
    p.add_argument('runs', nargs='+', help='run directories, metrics JSON files or globs')
    p.add_argument('--sort', help='metric to sort by (default: the first metric column)')
    p.add_argument('--ascending', action='store_true', help='smallest first')
    p.add_argument('--out', action='append', default=[],
                   help='write the table here; .md, .csv or .json picks the format (repeatable)')
    p.add_argument('--format', choices=sorted(FORMATS), default='md',
                   help='format printed to stdout when there is no --out')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    outs = []
    for path in args.out:
        ext = osp.splitext(path)[1].lstrip('.').lower()
        if ext not in FORMATS:
            raise CLIError(f'--out {path}: extension must be one of '
                           f'{", ".join("." + f for f in sorted(FORMATS))}')
        outs.append((path, FORMATS[ext]))
    rows, skipped, unmatched = collect(args.runs)
    if not rows:  # nothing to tabulate: one error line says why
        causes = [f'{p}: matches no file' for p in unmatched] + [
            f'{p}: {r}' for p, r in skipped]
        raise CLIError('; '.join(causes) or 'no metrics JSON with "<dataset>/<metric>" '
                       f'numbers in {" ".join(args.runs)}')
    for pat in unmatched:
        report('leaderboard', f'{pat}: matches no file', sys.stderr)
    for path, reason in skipped:
        report('leaderboard', f'skipped {path}: {reason}', sys.stderr)
    try:
        rows = sort_rows(rows, args.sort, descending=not args.ascending)
    except KeyError:
        from lowlight_mm.evaluation.leaderboard import metric_columns
        raise CLIError(f'--sort {args.sort}: no run has that metric '
                       f'(metrics: {", ".join(metric_columns(rows))})') from None
    for path, fmt in outs:
        atomic_write_text(path, fmt(rows))
        print(f'wrote {path} ({len(rows)} rows)')
    if not outs:
        sys.stdout.write(FORMATS[args.format](rows))
    return EXIT_PARTIAL if skipped or unmatched else 0


if __name__ == '__main__':
    raise SystemExit(main())
