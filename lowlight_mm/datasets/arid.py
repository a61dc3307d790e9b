"""ARID v1.0 tables and split lists, and the ARID-5 subset shared with NTU-60.

ARID (Xu et al., 2021) has 11 classes of 320x240 clips at 30 fps, and split
lists of tab-separated lines ``idx<TAB>label<TAB>Class/Class_A_B.avi`` (a train
and a test list for each of splits 1-3). ARID-5 keeps the five classes an
NTU-60 model knows, in this order (the order of every ARID-5 label, score
vector and confusion matrix of the package)::

    0 drink     ARID Drink  NTU-60  0 drink water
    1 jump      ARID Jump   NTU-60 26 jump up
    2 pickup    ARID Pick   NTU-60  5 pickup
    3 sit down  ARID Sit    NTU-60  7 sitting down
    4 stand up  ARID Stand  NTU-60  8 standing up

Split 1's test list holds 302 ARID-5 clips (:data:`ARID5_TEST1_COUNTS`).
Pure: stdlib, numpy and the pure bridge; no torch and no mm* package.
"""
import os
import os.path as osp
import re
from collections import Counter
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..bridge.skeleton import VideoJob
from ..utils.cli import InputError

__all__ = ['ARID_CLASSES', 'ARID5_CLASSES', 'ARID5_NAMES', 'ARID5_NTU60', 'ARID5_TO_NTU60',
           'NTU60_NAMES', 'ARID_IMG_SHAPE', 'ARID_FPS', 'ARID5_TEST1_COUNTS',
           'SplitListError', 'SplitEntry', 'parse_split_list', 'split_name_of',
           'val_name_of', 'stratified_holdout', 'holdout_lines', 'find_pose_file', 'build_jobs',
           'class_map']

#: The 11 ARID v1.0 classes; a class's index is its ARID label.
ARID_CLASSES: Tuple[str, ...] = ('Drink', 'Jump', 'Pick', 'Pour', 'Push', 'Run', 'Sit',
                                 'Stand', 'Turn', 'Walk', 'Wave')
#: ARID-5, in ARID-5 label order: ARID class names ...
ARID5_CLASSES: Tuple[str, ...] = ('Drink', 'Jump', 'Pick', 'Sit', 'Stand')
#: ... the names reports print ...
ARID5_NAMES: Tuple[str, ...] = ('drink', 'jump', 'pickup', 'sit down', 'stand up')
#: ... and the NTU-60 label (0-based: A1 drink water is 0) of each.
ARID5_NTU60: Tuple[int, ...] = (0, 26, 5, 7, 8)
ARID5_TO_NTU60: Dict[str, int] = dict(zip(ARID5_CLASSES, ARID5_NTU60))
NTU60_NAMES: Dict[int, str] = {0: 'drink water', 26: 'jump up', 5: 'pickup',
                               7: 'sitting down', 8: 'standing up'}
ARID_IMG_SHAPE = (240, 320)  # (h, w) of every ARID v1.0 clip
ARID_FPS = 30
#: ARID v1.0 split 1, test list: clips per ARID-5 class (302 in all).
ARID5_TEST1_COUNTS: Dict[str, int] = {'Drink': 79, 'Jump': 78, 'Pick': 50, 'Sit': 51,
                                      'Stand': 44}

#: ``(line number, ARID label, ARID class, clip path 'Class/Class_A_B.avi')``.
SplitEntry = Tuple[int, int, str, str]


class SplitListError(InputError):
    """A split list that cannot be read or has a malformed line."""


def parse_split_list(path: str) -> List[SplitEntry]:
    """Read an ARID split list.

    Args:
        path (str): tab-separated lines ``idx<TAB>label<TAB>Class/Class_A_B.avi``.

    Returns:
        list[SplitEntry]: one ``(line, ARID label, class, clip)`` per clip.

    Raises:
        SplitListError: a malformed line, an unknown class, or a label that is
            not the class's ARID index; the message names the file and line.
    """
    try:
        with open(path, encoding='utf-8') as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise SplitListError(f'--split-list {path}: cannot read: {e}') from None
    out = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        parts = line.rstrip('\r').split('\t')
        if len(parts) != 3 or not parts[0].strip().isdigit() or not parts[1].strip().isdigit():
            raise SplitListError(f'{path}: line {n}: expected idx<TAB>label<TAB>'
                                 f'Class/clip.avi, got {line!r}')
        label, clip = int(parts[1]), parts[2].strip().replace('\\', '/')
        cls = clip.split('/')[0] if '/' in clip else clip.split('_')[0]
        if cls not in ARID_CLASSES:
            raise SplitListError(f'{path}: line {n}: unknown ARID class {cls!r} in {clip!r}; '
                                 f'classes: {", ".join(ARID_CLASSES)}')
        if label != ARID_CLASSES.index(cls):
            raise SplitListError(f'{path}: line {n}: label {label} does not match class '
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


def val_name_of(split: str) -> str:
    """The hold-out split's name: ``'train1'`` -> ``'val1'``, ``'x'`` -> ``'x_val'``."""
    return 'val' + split[5:] if split.startswith('train') else split + '_val'


def stratified_holdout(labels: Sequence[int], fraction: float, seed: int = 0) -> List[int]:
    """Indices of a seeded, class-stratified hold-out.

    Each class gives ``round(fraction * n_class)`` of its items (at least one
    when ``fraction > 0``), drawn without replacement by
    ``numpy.random.default_rng(seed)``, so the hold-out keeps the class
    proportions and is the same on every machine.

    Args:
        labels (Sequence[int]): (N,) class of each item.
        fraction (float): in (0, 1]; 1 takes every item.
        seed (int): the generator's seed.

    Returns:
        list[int]: the chosen indices, ascending (the list's own order).
    """
    if not 0 < fraction <= 1:
        raise ValueError(f'fraction must be in (0, 1], got {fraction}')
    labels = np.asarray(labels)
    rng = np.random.default_rng(seed)
    chosen = []
    for c in np.unique(labels):  # sorted: the draw order does not depend on the list
        idx = np.flatnonzero(labels == c)
        k = min(len(idx), max(1, int(round(fraction * len(idx)))))
        chosen.extend(rng.choice(idx, size=k, replace=False).tolist())
    return sorted(chosen)


def holdout_lines(path: str, fraction: float = 0.2, seed: int = 0,
                  all_classes: bool = False) -> List[str]:
    """The lines of split list ``path`` that :func:`build_jobs` holds out.

    The same clips as ``build_jobs([path], holdout=<its split>, ...)`` gives as
    the validation split, as the list's own lines: written to a file
    (``split1_val.txt``), it is a split list that pose extraction and
    :func:`build_jobs` read like ARID's own.

    Args:
        path (str): an ARID split list (e.g. ``split1_train.txt``).
        fraction (float): see :func:`stratified_holdout`.
        seed (int): see :func:`stratified_holdout`.
        all_classes (bool): hold out from all 11 classes, not ARID-5.

    Returns:
        list[str]: the chosen lines, in the list's order.
    """
    entries = [e for e in parse_split_list(path) if all_classes or e[2] in ARID5_CLASSES]
    if not entries:
        raise SplitListError(f'{path}: no clip of the kept classes to hold out')
    with open(path, encoding='utf-8') as f:
        lines = f.read().splitlines()
    keep = stratified_holdout([e[1] for e in entries], fraction, seed)
    return [lines[entries[i][0] - 1].rstrip('\r') for i in keep]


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


def build_jobs(root: str, lists: Sequence[str], all_classes: bool = False,
               holdout: Optional[str] = None, holdout_fraction: float = 0.2,
               seed: int = 0):
    """Conversion jobs, splits, errors and per-class counts for split lists.

    Args:
        root (str): the pose-results folder (ARID's ``Class/clip`` layout).
        lists (Sequence[str]): split-list files; each becomes a split named
            by :func:`split_name_of`.
        all_classes (bool): keep all 11 classes with their ARID labels,
            instead of ARID-5 with ARID-5 labels.
        holdout (str, optional): a split name (e.g. ``'train1'``); a
            stratified ``holdout_fraction`` of its clips (seed ``seed``) also
            becomes the split :func:`val_name_of` (e.g. ``'val1'``).
        holdout_fraction (float): see :func:`stratified_holdout`.
        seed (int): see :func:`stratified_holdout`.

    Returns:
        tuple: ``(jobs [VideoJob], {split: [frame_dir]}, errors [str],
        {split: Counter(ARID class)})``.

    Raises:
        SplitListError: a bad list, a split given twice, an unknown hold-out.
    """
    jobs, splits, errors, counts, seen, classes = [], {}, [], {}, {}, {}
    for lst in lists:
        name = split_name_of(lst)
        if name in splits:
            raise SplitListError(f'--split-list {lst}: split name {name!r} given twice')
        splits[name], counts[name] = [], Counter()
        for n, arid_label, cls, clip in parse_split_list(lst):
            if not all_classes and cls not in ARID5_CLASSES:
                continue
            frame_dir = osp.splitext(clip)[0]
            splits[name].append(frame_dir)
            counts[name][cls] += 1
            classes[frame_dir] = cls
            if frame_dir in seen:
                continue
            label = arid_label if all_classes else ARID5_CLASSES.index(cls)
            path = find_pose_file(root, clip)
            seen[frame_dir] = path
            if path is None:
                errors.append(f'{lst}: line {n}: no pose file for {clip} under {root} '
                              f'(looked for {frame_dir}.json, {frame_dir}/alphapose-results'
                              f'.json, {frame_dir}.pkl)')
                continue
            jobs.append(VideoJob(path, frame_dir, label, ARID_IMG_SHAPE))
    if holdout is not None:
        if holdout not in splits:
            raise SplitListError(f'--holdout {holdout}: no such split; the split lists give '
                                 f'{", ".join(splits)}')
        val = val_name_of(holdout)
        if val in splits:
            raise SplitListError(f'--holdout {holdout}: its hold-out {val!r} is also a '
                                 'split list')
        members = splits[holdout]
        keep = stratified_holdout([ARID_CLASSES.index(classes[d]) for d in members],
                                  holdout_fraction, seed) if members else []
        splits[val] = [members[i] for i in keep]
        counts[val] = Counter(classes[d] for d in splits[val])
    return jobs, splits, errors, counts


def class_map(all_classes: bool = False) -> dict:
    """The class-name map written beside the annotations, for reports.

    Returns:
        dict: ``label_space`` ('ARID-5' or 'ARID') and ``classes``, a list in
        label order; for ARID-5 each entry is ``dict(name, arid, arid_label,
        ntu60, ntu60_name)``.
    """
    if all_classes:
        return dict(label_space='ARID', classes=[dict(name=c, arid=c, arid_label=i)
                                                 for i, c in enumerate(ARID_CLASSES)])
    return dict(label_space='ARID-5',
                classes=[dict(name=name, arid=c, arid_label=ARID_CLASSES.index(c), ntu60=k,
                              ntu60_name=NTU60_NAMES[k])
                         for name, c, k in zip(ARID5_NAMES, ARID5_CLASSES, ARID5_NTU60)])
