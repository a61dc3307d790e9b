"""The demo's claims and goals over several training runs, side by side.

    python tools/demo/run_demo.py --train --seed 1 --work-dir work_dirs/demo_seed1   # one per seed
    python tools/demo/demo_spread.py work_dirs/demo work_dirs/demo_seed1 \\
        work_dirs/demo_seed2 --out work_dirs/spread.md --json work_dirs/spread.json

Each argument is a demo work directory with its ``report.json``. The output
has one row per run (its seed read from the training commands in
``stages.json``), then each of the paper's five claims and each of the
demo's goals with the runs in which it holds. The runs are not pooled into
one test (lowlight_mm/evaluation/demo_spread.py says why).
"""
import argparse
import sys

from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('runs', nargs='+', metavar='WORK_DIR', help="demo work directories")
    p.add_argument('--out', help='Markdown file to write (default: print only)')
    p.add_argument('--json', help='JSON file to write')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if len(set(args.runs)) != len(args.runs):
        raise CLIError('a work directory is given twice; each run counts once')
    from lowlight_mm.evaluation.demo_spread import load_run, spread, spread_markdown
    from lowlight_mm.fileio import atomic_dump_json, atomic_write_text
    sp = spread([load_run(r) for r in args.runs])
    text = spread_markdown(sp)
    if args.out:
        atomic_write_text(args.out, text)
    if args.json:
        atomic_dump_json(sp, args.json, indent=2)
    print(text, end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
