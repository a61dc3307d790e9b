"""Publish a training checkpoint: keep what inference needs, name it by its hash.

    python tools/model_converters/publish_model.py IN.pth OUT_PREFIX

writes ``OUT_PREFIX_<YYYYMMDD>-<sha8>.pth`` holding only ``meta`` and
``state_dict`` (``--save-keys`` changes that) and prints its path, full
sha256, the sizes before and after, and the keys dropped. Every later load of
the file (tools/test.py, tools/train.py's load_from/--resume, init_model,
init_recognizer) checks its sha256 against the name before unpickling
(lowlight_mm/checkpoint.py).

``--classes A B ...`` writes the class names into ``meta['dataset_meta']['classes']``
first, where mmengine's Runner keeps the training dataset's metainfo (and
where ``ActionModel`` and ``video_actions.py`` read the names); the weights
are untouched.
"""
import argparse
import os.path as osp
import tempfile

from lowlight_mm.checkpoint import DEFAULT_SAVE_KEYS, publish_checkpoint
from lowlight_mm.utils.cli import cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('in_file', help='checkpoint to publish (.pth)')
    parser.add_argument('out_prefix',
                        help='output path without the _<YYYYMMDD>-<sha8>.pth suffix')
    parser.add_argument('--save-keys', nargs='+',
                        help='top-level keys to keep, each required (default: '
                        f'{" ".join(DEFAULT_SAVE_KEYS)}, meta only if present)')
    parser.add_argument('--classes', nargs='+', metavar='NAME',
                        help="class names, in the head's order, into meta['dataset_meta']")
    return parser.parse_args(argv)


def _with_classes(in_file, classes, tmp_dir):
    """A copy of the checkpoint with ``meta['dataset_meta']['classes']`` set, in ``tmp_dir``."""
    import torch

    from lowlight_mm.checkpoint import read_checkpoint
    ckpt = read_checkpoint(in_file)
    if not isinstance(ckpt, dict):
        return in_file  # publish_checkpoint names what it is
    meta = dict(ckpt.get('meta') or {})
    meta['dataset_meta'] = dict(meta.get('dataset_meta') or {}, classes=list(classes))
    path = osp.join(tmp_dir, 'with_classes.pth')
    torch.save(dict(ckpt, meta=meta), path)
    return path


def _mib(n):
    return f'{n / 2**20:.2f} MiB'


@cli_main
def main(argv=None):
    args = parse_args(argv)
    import lowlight_mm  # noqa: F401  (compat: weights-only allowlist, hash check)
    from lowlight_mm.fileio import check_output_location
    # the folder of <out_prefix>_<date>-<hash>.pth, before the checkpoint is read
    check_output_location(osp.dirname(osp.abspath(args.out_prefix)), 'out_prefix',
                          folder=True)
    with tempfile.TemporaryDirectory(prefix='publish_') as tmp:
        src = _with_classes(args.in_file, args.classes, tmp) if args.classes else args.in_file
        res = publish_checkpoint(src, args.out_prefix, args.save_keys)
    print(f'path     {res.path}')
    print(f'sha256   {res.sha256}')
    print(f'size     {_mib(res.size_in)} -> {_mib(res.size_out)}')
    print(f'kept     {", ".join(res.kept)}')
    print(f'dropped  {", ".join(res.dropped) if res.dropped else "(nothing)"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
