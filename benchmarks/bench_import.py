"""Import time of lowlight_mm against the upstream imports it wraps.

Peer: ``import mmpose.models, mmaction.models`` (with the DRN placeholder that
mmaction2 1.2.0 needs), the floor any plugin registering into both pays.
Each is timed in a fresh interpreter, median of --repeat runs.
"""
import argparse
import statistics
import subprocess
import sys
import time


# The upstream imports alone, with a bare stand-in for mmaction2's missing DRN module.
PEER = ('import sys, types\n'
        'p = types.ModuleType("mmaction.models.localizers.drn"); p.__path__ = []\n'
        'm = types.ModuleType("mmaction.models.localizers.drn.drn"); m.DRN = object\n'
        'sys.modules[p.__name__] = p; sys.modules[m.__name__] = m\n'
        'import mmpose.models, mmaction.models\n')


def time_import(code, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-W', 'ignore', '-c', code], check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--quick', action='store_true', help='one run each')
    args = parser.parse_args(argv)
    n = 1 if args.quick else args.repeat
    base = time_import('pass', n)
    ours = time_import('import lowlight_mm', n) - base
    peer = time_import(PEER, n) - base
    print(f'import_time: ours {ours:.2f} s, peer (mmpose.models + mmaction.models) '
          f'{peer:.2f} s, ratio {ours / peer:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
