"""Build ARID-5 skeleton annotations from ARID split lists and per-clip poses.

ARID-5 is the five ARID classes shared with NTU-60, labelled in ARID-5 order
(0 drink, 1 jump, 2 pickup, 3 sit down, 4 stand up; the tables are in
``lowlight_mm/datasets/arid.py``). Each split list becomes a split of the
pickle (``split1_test.txt`` -> ``test1``). The validation subset on which
``threshold_sweep.py`` picks the threshold method is a seeded,
class-stratified fraction of the train list (docs/evaluation.md says why):
``--write-holdout split1_val.txt`` writes it as a split list of its own
(before any pose is extracted, so only those clips need poses), and
``--holdout train1`` adds it as split ``val1`` when the whole train list has
poses.

The poses come from per-clip AlphaPose JSON (or MMPose dumps) under a results
folder that mirrors ARID's ``Class/clip`` layout: ``Drink/Drink_1_1.json``,
``Drink/Drink_1_1/alphapose-results.json`` or ``Drink/Drink_1_1.pkl``.

Examples::

    # the validation list: 20% of each ARID-5 class of split 1's train list, seed 0
    python tools/dataset_converters/arid_to_mmaction.py \\
        --split-list ARID/list/split1_train.txt --write-holdout ARID/list/split1_val.txt

    # poses (extract_poses.py) -> the annotation pickle with splits val1 and test1
    python tools/dataset_converters/arid_to_mmaction.py --results data/arid/poses_mb \\
        --split-list ARID/list/split1_val.txt ARID/list/split1_test.txt \\
        --out data/skeleton/arid5_mb.pkl

Exit codes: 0 ok, 2 bad input (nothing written), 3 some clips had no poses
(the others are written).
"""
import argparse
import os.path as osp

from lowlight_mm.apis.skeleton_conversion import (add_conversion_args, check_conversion_args,
                                                  convert_and_write)
from lowlight_mm.datasets.arid import ARID_CLASSES, build_jobs, class_map, holdout_lines
from lowlight_mm.fileio import atomic_dump_json, atomic_write_text, check_output_location
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description='Build ARID-5 (the ARID classes shared with NTU-60, ARID-5 labels) '
                    'skeleton annotations from per-clip AlphaPose / MMPose results.')
    p.add_argument('--results',
                   help='results folder mirroring ARID\'s Class/clip layout (required '
                        'unless --write-holdout)')
    p.add_argument('--split-list', nargs='+', required=True,
                   help='ARID split list(s): idx<TAB>label<TAB>Class/clip.avi; one split each')
    p.add_argument('--holdout', metavar='SPLIT',
                   help='also write a seeded, class-stratified hold-out of SPLIT (e.g. '
                        'train1) as the validation split (val1)')
    p.add_argument('--holdout-fraction', type=float, default=0.2,
                   help='fraction of each class held out (default 0.2; 1 = all of SPLIT)')
    p.add_argument('--seed', type=int, default=0, help='hold-out seed (default 0)')
    p.add_argument('--write-holdout', metavar='LIST',
                   help='write the hold-out of the one --split-list as a split list LIST '
                        '(e.g. split1_val.txt) and stop; needs no poses')
    p.add_argument('--class-map', help='where to write the class-name map JSON '
                   '(default: beside --out, <out>_classes.json)')
    p.add_argument('--all-classes', action='store_true',
                   help='keep all 11 ARID classes with ARID labels (not ARID-5)')
    add_conversion_args(p, out_required=False)
    return p.parse_args(argv)


@cli_main
def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 2 bad input, 3 some clips failed)."""
    args = parse_args(argv)
    if not 0 < args.holdout_fraction <= 1:
        raise CLIError(f'--holdout-fraction must be in (0, 1], got {args.holdout_fraction}')
    if args.write_holdout:
        if len(args.split_list) != 1:
            raise CLIError('--write-holdout: give exactly one --split-list (the train list)')
        check_output_location(args.write_holdout, '--write-holdout', error=CLIError)
        lines = holdout_lines(args.split_list[0], args.holdout_fraction, args.seed,
                              args.all_classes)
        atomic_write_text(args.write_holdout, '\n'.join(lines) + '\n')
        print(f'wrote {args.write_holdout}: {len(lines)} clips held out of '
              f'{args.split_list[0]} ({args.holdout_fraction:g} of each class, seed '
              f'{args.seed})')
        return 0
    if args.results is None or args.out is None:
        raise CLIError('--results and --out are required (unless --write-holdout)')
    check_conversion_args(args)
    # both outputs before any clip is read
    check_output_location(args.out, '--out', error=CLIError)
    check_output_location(args.class_map or osp.splitext(args.out)[0] + '_classes.json',
                          '--class-map' if args.class_map else '--out (its class map)',
                          error=CLIError)
    if not osp.isdir(args.results):
        raise CLIError(f'--results {args.results}: not a folder')
    jobs, splits, errors, counts = build_jobs(
        args.results, args.split_list, args.all_classes, holdout=args.holdout,
        holdout_fraction=args.holdout_fraction, seed=args.seed)
    for name, c in counts.items():
        print(f'{name}: {sum(c.values())} clips (' + ', '.join(
            f'{k} {c[k]}' for k in ARID_CLASSES if c[k]) + ')')
    rc = convert_and_write(args, jobs, errors, splits)
    out = args.class_map or osp.splitext(args.out)[0] + '_classes.json'
    atomic_dump_json(class_map(args.all_classes), out, indent=2)
    print(f'wrote {out}')
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
