"""Write a model's metafile entry from measurements, and render the model-zoo tables.

Update an entry (nothing typed by hand: metrics from tools/test.py --out,
parameters and FLOPs from the built config, sha256 and trained epochs from
the published checkpoint):

    python tools/misc/update_metafile.py configs/pose/metafile.yml \\
        --config configs/pose/td-hm_res18_toy-128x96.py \\
        --metrics work_dirs/zoo/metrics.json --dataset coco='Toy world val' \\
        --checkpoint work_dirs/zoo/td-hm_res18_toy-128x96_20261215-0123abcd.pth

Render docs/model_zoo.md and README's block between the model-zoo markers
from model-index.yml (``--render`` alone, or after an update):

    python tools/misc/update_metafile.py --render

``--check`` renders without writing and exits 1 if a file disagrees.
"""
import argparse
import os.path as osp
import sys

from lowlight_mm.utils.cli import cli_main

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))


def _key_value(text):
    if '=' not in text:
        raise argparse.ArgumentTypeError(f'expected PREFIX=NAME, got {text!r}')
    k, v = text.split('=', 1)
    return k, v


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='\n'.join(__doc__.splitlines()[1:]))
    p.add_argument('metafile', nargs='?', help='configs/<pose|action>/metafile.yml to update')
    p.add_argument('--config', help="the model's config")
    p.add_argument('--name', help="the model's Name (default: the config's stem)")
    p.add_argument('--metrics', nargs='+', default=[],
                   help='tools/test.py --out JSON file(s)')
    p.add_argument('--dataset', type=_key_value, action='append', default=[],
                   metavar='PREFIX=NAME', help="Dataset name of a metric prefix, e.g. "
                   "coco='COCO val2017' (repeatable; default: the prefix)")
    p.add_argument('--checkpoint', help='published checkpoint: a path or a URL')
    p.add_argument('--sha256', help='its full sha256 (required for a URL)')
    p.add_argument('--collection', help='In Collection (default: the only one)')
    p.add_argument('--training-data', help='overrides the Training Data read from the config')
    p.add_argument('--training-resources', help="e.g. '1x H100' or '2-core CPU'")
    p.add_argument('--paper-results', help='JSON list of {Task, Dataset, Metrics, Source}: '
                   'figures reported by the paper (their own column; never measured here)')
    p.add_argument('--no-flops', action='store_true', help='do not count FLOPs')
    p.add_argument('--config-fallback', action='store_true',
                   help="a checkpoint whose meta has no usable 'cfg': read epochs, batch size "
                        'and training data from --config instead of refusing it')
    p.add_argument('--render', action='store_true',
                   help='render docs/model_zoo.md and the README block from --index')
    p.add_argument('--check', action='store_true',
                   help='with --render: write nothing, exit 1 if a file disagrees')
    p.add_argument('--index', default=osp.join(ROOT, 'model-index.yml'))
    p.add_argument('--readme', default=osp.join(ROOT, 'README.md'),
                   help='README whose model-zoo block is replaced (left alone without markers)')
    p.add_argument('--zoo-doc', default=osp.join(ROOT, 'docs', 'model_zoo.md'))
    p.add_argument('--print-block', action='store_true',
                   help='print the README block to stdout')
    args = p.parse_args(argv)
    if not args.metafile and not args.render:
        p.error('give a METAFILE to update, or --render')
    if args.metafile and not args.config:
        p.error('updating a metafile needs --config')
    return args


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if args.metafile:
        import lowlight_mm  # noqa: F401  (registration, checkpoint allowlist)
        from lowlight_mm.evaluation.metafile import parse_paper_results, update_model_entry
        paper = parse_paper_results(args.paper_results) if args.paper_results else None
        name = args.name or osp.splitext(osp.basename(args.config))[0]
        entry, notes = update_model_entry(
            args.metafile, name, args.config, args.metrics, args.checkpoint,
            sha256=args.sha256, collection=args.collection, datasets=dict(args.dataset),
            training_data=args.training_data, training_resources=args.training_resources,
            paper_results=paper, flops=not args.no_flops, config_fallback=args.config_fallback)
        print(f'{args.metafile}: {name} updated')
        for n in notes:
            print(f'note: {n}')
    if args.render:
        from lowlight_mm.evaluation.model_zoo import render_zoo_files
        stale, block, notes = render_zoo_files(args.index, args.readme, args.zoo_doc,
                                               write=not args.check)
        for n in notes:
            print(n)
        if not args.check:
            for p in stale:
                print(f'wrote {p}')
        if args.print_block:
            print(block)
        if args.check and stale:
            print('stale (run tools/misc/update_metafile.py --render): ' + ', '.join(stale),
                  file=sys.stderr)
            return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
