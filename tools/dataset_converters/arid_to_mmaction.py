"""Build ARID-5 skeleton annotations: the ARID classes shared with NTU-60.

ARID v1 (Xu et al., 2021) has 11 classes, 320x240 clips at 30 fps, and split
lists of tab-separated lines ``idx<TAB>label<TAB>Class/Class_A_B.avi`` (a train
and a test list for each of splits 1-3). The five classes it shares with
NTU-60 are kept and labelled with their NTU-60 index, so an NTU-60 ST-GCN can
be tested on them directly::

    Drink -> 0 (drink water)   Pick  -> 5 (pickup)   Sit -> 7 (sitting down)
    Stand -> 8 (standing up)   Jump  -> 26 (jump up)

The poses come from per-clip AlphaPose JSON (or MMPose dumps) under a results
folder that mirrors ARID's ``Class/clip`` layout: ``Drink/Drink_1_1.json``,
``Drink/Drink_1_1/alphapose-results.json`` or ``Drink/Drink_1_1.pkl``. Split-1
test holds 302 ARID-5 clips (Drink 79, Jump 78, Pick 50, Sit 51, Stand 44).

Example::

    python tools/dataset_converters/arid_to_mmaction.py \\
        --results data/arid/alphapose --split-list data/arid/split1_test.txt \\
        --out data/skeleton/arid5_test1.pkl --check
"""
import argparse
import os
import os.path as osp
import re
import sys
from collections import Counter
from typing import Dict, List, Optional, Tuple

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))
import alphapose_to_mmaction as a2m  # noqa: E402

from lowlight_mm.bridge.skeleton import VideoJob  # noqa: E402
from lowlight_mm.fileio import atomic_dump_json  # noqa: E402

ARID_CLASSES: Tuple[str, ...] = ('Drink', 'Jump', 'Pick', 'Pour', 'Push', 'Run', 'Sit',
                                 'Stand', 'Turn', 'Walk', 'Wave')
#: ARID class -> NTU-60 label (0-based: A1 drink water is 0).
ARID5_TO_NTU60: Dict[str, int] = {'Drink': 0, 'Pick': 5, 'Sit': 7, 'Stand': 8, 'Jump': 26}
NTU60_NAMES: Dict[int, str] = {0: 'drink water', 5: 'pickup', 7: 'sitting down',
                               8: 'standing up', 26: 'jump up'}
ARID_IMG_SHAPE = (240, 320)  # (h, w) of every ARID v1 clip
ARID_FPS = 30


def parse_split_list(path: str) -> List[Tuple[int, int, str, str]]:
    """Read an ARID split list.

    Args:
        path (str): Tab-separated lines ``idx<TAB>label<TAB>Class/Class_A_B.avi``.

    Returns:
        list[tuple]: ``(line number, ARID label, class name, clip path)``.

    Raises:
        a2m.CliError: a malformed line, an unknown class, or a label that is
            not the class's ARID index; the message names the file and line.
    """
    try:
        with open(path, encoding='utf-8') as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise a2m.CliError(f'--split-list {path}: cannot read: {e}') from None
    out = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        parts = line.rstrip('\r').split('\t')
        if len(parts) != 3 or not parts[0].strip().isdigit() or not parts[1].strip().isdigit():
            raise a2m.CliError(f'{path}: line {n}: expected idx<TAB>label<TAB>Class/clip.avi, '
                               f'got {line!r}')
        label, clip = int(parts[1]), parts[2].strip().replace('\\', '/')
        cls = clip.split('/')[0] if '/' in clip else clip.split('_')[0]
        if cls not in ARID_CLASSES:
            raise a2m.CliError(f'{path}: line {n}: unknown ARID class {cls!r} in {clip!r}; '
                               f'classes: {", ".join(ARID_CLASSES)}')
        if label != ARID_CLASSES.index(cls):
            raise a2m.CliError(f'{path}: line {n}: label {label} does not match class '
                               f'{cls!r} (ARID index {ARID_CLASSES.index(cls)})')
        out.append((n, label, cls, clip))
    return out


def split_name_of(path: str) -> str:
    """``'test1'`` for ``.../ARID_split1_test.txt``-like names, else the file stem."""
    stem = osp.splitext(osp.basename(path))[0]
    kind = re.search(r'(train|test|val)', stem, re.I)
    num = re.search(r'split[_-]?(\d+)', stem, re.I)
    if kind and num:
        return f'{kind.group(1).lower()}{num.group(1)}'
    return stem


def find_pose_file(root: str, clip: str) -> Optional[str]:
    """The pose file of ``Class/clip.avi`` under ``root``, or None."""
    stem = osp.splitext(clip)[0]
    for cand in (stem + '.json', osp.join(stem, 'alphapose-results.json'), stem + '.pkl',
                 stem + '.pickle'):
        p = osp.join(root, cand)
        if osp.isfile(p):
            return p
    d = osp.join(root, stem)
    if osp.isdir(d) and any(n.endswith('.json') for n in os.listdir(d)):
        return d  # an MMPose folder of per-frame predictions
    return None


def build_jobs(root: str, lists: List[str], all_classes: bool = False
               ) -> Tuple[List[VideoJob], Dict[str, List[str]], List[str], Dict[str, Counter]]:
    """Jobs, splits, errors and per-class counts for the given split lists.

    Args:
        root (str): The results folder (``Class/clip`` layout).
        lists (list[str]): Split-list files; each becomes a split.
        all_classes (bool): Keep all 11 classes with their ARID labels
            instead of ARID-5 with NTU-60 labels.

    Returns:
        tuple: ``(jobs, {split: [frame_dir]}, errors, {split: Counter(class)})``.
    """
    jobs, splits, errors, counts, seen = [], {}, [], {}, {}
    for lst in lists:
        name = split_name_of(lst)
        if name in splits:
            raise a2m.CliError(f'--split-list {lst}: split name {name!r} given twice')
        splits[name], counts[name] = [], Counter()
        for n, arid_label, cls, clip in parse_split_list(lst):
            if not all_classes and cls not in ARID5_TO_NTU60:
                continue
            frame_dir = osp.splitext(clip)[0]
            splits[name].append(frame_dir)
            counts[name][cls] += 1
            if frame_dir in seen:
                continue
            label = arid_label if all_classes else ARID5_TO_NTU60[cls]
            path = find_pose_file(root, clip)
            seen[frame_dir] = path
            if path is None:
                errors.append(f'{lst}: line {n}: no pose file for {clip} under {root} '
                              f'(looked for {frame_dir}.json, {frame_dir}/alphapose-results'
                              f'.json, {frame_dir}.pkl)')
                continue
            jobs.append(VideoJob(path, frame_dir, label, ARID_IMG_SHAPE))
    return jobs, splits, errors, counts


def class_map(all_classes: bool = False) -> dict:
    """The class-name map written beside the annotations, for reports."""
    if all_classes:
        return dict(label_space='ARID', classes={i: c for i, c in enumerate(ARID_CLASSES)})
    return dict(label_space='NTU-60',
                classes={ARID5_TO_NTU60[c]: dict(arid=c, arid_label=ARID_CLASSES.index(c),
                                                  ntu60=NTU60_NAMES[ARID5_TO_NTU60[c]])
                         for c in ARID_CLASSES if c in ARID5_TO_NTU60})


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description='Build ARID-5 (the ARID classes shared with NTU-60, NTU-60 labels) '
                    'skeleton annotations from per-clip AlphaPose / MMPose results.')
    p.add_argument('--results', required=True,
                   help='results folder mirroring ARID\'s Class/clip layout')
    p.add_argument('--split-list', nargs='+', required=True,
                   help='ARID split list(s): idx<TAB>label<TAB>Class/clip.avi; one split each')
    p.add_argument('--class-map', help='where to write the class-name map JSON '
                   '(default: beside --out, <out>_classes.json)')
    p.add_argument('--all-classes', action='store_true',
                   help='keep all 11 ARID classes with ARID labels (not ARID-5)')
    a2m.add_conversion_args(p)
    return p.parse_args(argv)


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 1 bad input, 2 some clips failed)."""
    args = parse_args(argv)
    try:
        a2m.check_conversion_args(args)
        if not osp.isdir(args.results):
            raise a2m.CliError(f'--results {args.results}: not a folder')
        jobs, splits, errors, counts = build_jobs(args.results, args.split_list,
                                                  args.all_classes)
    except a2m.CliError as e:
        print(f'error: {e}', file=sys.stderr)
        return 1
    for name, c in counts.items():
        print(f'{name}: {sum(c.values())} clips (' + ', '.join(
            f'{k} {c[k]}' for k in ARID_CLASSES if c[k]) + ')')
    rc = a2m.run(args, jobs, errors, splits)
    if rc != 1:
        out = args.class_map or osp.splitext(args.out)[0] + '_classes.json'
        atomic_dump_json(class_map(args.all_classes), out, indent=2)
        print(f'wrote {out}')
    return rc


if __name__ == '__main__':
    sys.exit(main())
