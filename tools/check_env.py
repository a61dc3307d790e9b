"""Print the versions of the lowlight_mm stack and fail loudly if any import fails.

Usage: python tools/check_env.py [--quiet]

Exit status: 0 when every import works, 1 when some fail (a broken
environment, not bad input: it reads no input, so the 2/3 codes of
:mod:`lowlight_mm.utils.cli` do not apply).
"""
import argparse
import importlib
import sys
import time

CHECKS = [
    # (name shown, module imported, how its version is read)
    ('numpy', 'numpy', '__version__'),
    ('torch', 'torch', '__version__'),
    ('torchvision', 'torchvision', '__version__'),
    ('cv2', 'cv2', '__version__'),
    ('mmengine', 'mmengine', '__version__'),
    ('mmcv', 'mmcv', '__version__'),
    ('mmcv.ops', 'mmcv.ops', None),
    ('xtcocotools', 'xtcocotools.coco', None),
    ('mmdet', 'mmdet', '__version__'),
    ('mmpose', 'mmpose', '__version__'),
    ('mmpose.models', 'mmpose.models', None),
    ('mmaction2', 'mmaction', '__version__'),
    ('lowlight_mm', 'lowlight_mm', '__version__'),
    ('mmaction.models', 'mmaction.models', None),
]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quiet', action='store_true', help='print only failures')
    args = parser.parse_args(argv)
    failures = []
    for name, module, attr in CHECKS:
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(module)
        except Exception as exc:  # report every failure, not only the first
            failures.append(f'{name}: {type(exc).__name__}: {exc}')
            continue
        if args.quiet:
            continue
        version = getattr(mod, attr) if attr else 'ok'
        if name == 'mmcv.ops':
            # The compiled extension, not just the Python package, must load.
            from mmcv.utils import ext_loader
            ext_loader.load_ext('_ext', ['nms'])
            version = 'ops load (nms found in mmcv._ext)'
        print(f'{name:16s} {version}  ({time.perf_counter() - t0:.2f}s)')
    if failures:
        print('FAILED imports:', file=sys.stderr)
        for line in failures:
            print('  ' + line, file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
