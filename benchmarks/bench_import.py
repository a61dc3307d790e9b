"""Import time of lowlight_mm against the upstream imports it plugs into.

``import lowlight_mm`` imports neither torch nor any mm* package; its modules
register when the upstream registries are first used. So the like-for-like
comparison is the whole cost of a usable stack:

- ours: ``import lowlight_mm``, then ``mmpose.models`` and ``mmaction.models``,
  then a lookup of a plugin class in each registry (``SIKRHead``,
  ``KeypointScoreFilter``), which imports and registers the plugin's modules;
- peer: ``import mmpose.models, mmaction.models`` alone (with the DRN
  placeholder that mmaction2 1.2.0 needs), the floor any plugin registering
  into both pays.

Each runs in a fresh interpreter, which reports two figures:

- ``import_time_in_process``: ``time.perf_counter()`` around the statements
  inside the interpreter;
- ``import_time_wall``: the interpreter's wall time minus that of a bare
  interpreter (``python -c pass``); it adds interpreter shutdown, which for
  torch is a few tenths of a second.

A third line times ``import lowlight_mm`` alone (in process; README's figure),
which has no peer: it does the upstream stack's work later, on first use.
All contenders run on one protocol (benchmarks/protocol.py): a warm-up run
each (the file cache), then ``--repeat`` interleaved rounds; median (min-max)
over all rounds.

    python benchmarks/bench_import.py [--repeat 5] [--quick]
"""
import argparse
import os.path as osp
import subprocess
import sys
import time

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))  # benchmarks/protocol.py
from protocol import Timing, interleaved, load_average, ratio_line  # noqa: E402

# The upstream imports alone, with a bare stand-in for mmaction2's missing DRN module.
PEER_SETUP = ('import sys, types\n'
              'p = types.ModuleType("mmaction.models.localizers.drn"); p.__path__ = []\n'
              'm = types.ModuleType("mmaction.models.localizers.drn.drn"); m.DRN = object\n'
              'sys.modules[p.__name__] = p; sys.modules[m.__name__] = m\n')
PEER_IMPORT = 'import mmpose.models, mmaction.models'
OURS_LIGHT = 'import lowlight_mm'
OURS_IMPORT = ('import lowlight_mm\n'
               'import mmpose.models, mmaction.models\n'
               'from mmpose.registry import MODELS\n'
               'from mmaction.registry import TRANSFORMS\n'
               'assert MODELS.get("SIKRHead") is not None\n'
               'assert TRANSFORMS.get("KeypointScoreFilter") is not None')


def child(setup, statement):
    """Code that runs ``statement`` after ``setup`` and prints its in-process seconds."""
    return (f'{setup}import time\nt0 = time.perf_counter()\n{statement}\n'
            'print(time.perf_counter() - t0)\n')


def run(code, in_process):
    """Run ``code`` in a fresh interpreter; record its printed in-process time."""
    def call():
        out = subprocess.run([sys.executable, '-W', 'ignore', '-c', code], check=True,
                             capture_output=True, text=True).stdout
        if in_process is not None:
            in_process.times.append(float(out.strip().splitlines()[-1]))
    return call


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5, help='timed rounds (default 5)')
    parser.add_argument('--quick', action='store_true', help='one round each')
    args = parser.parse_args(argv)
    n = 1 if args.quick else args.repeat
    inproc = {name: Timing(name) for name in ('ours', 'peer', 'light')}
    t = interleaved(dict(bare=run('pass', None),
                         ours=run(child('', OURS_IMPORT), inproc['ours']),
                         peer=run(child(PEER_SETUP, PEER_IMPORT), inproc['peer']),
                         light=run(child('', OURS_LIGHT), inproc['light'])),
                    n, warmup=1)
    for name in inproc:  # the warm-up run's in-process figure is not a round
        inproc[name].times = inproc[name].times[1:]
        # Wall time of the import: this round's interpreter minus the bare one's.
        t[name].times = [a - b for a, b in zip(t[name].times, t['bare'].times)]
    print(f'# fresh interpreters; 1 warm-up run each, then {n} interleaved rounds; '
          f'median (min-max); {load_average()}')
    what = ('ours = lowlight_mm + mmpose.models + mmaction.models + plugin registered; '
            'peer = mmpose.models + mmaction.models')
    ratio_line('import_time_in_process', inproc['ours'], inproc['peer'], 1, 's', note=what)
    ratio_line('import_time_wall', t['ours'], t['peer'], 1, 's',
               note=what + '; bare interpreter subtracted, shutdown included')
    print(f'import_lowlight_mm_alone: ours {inproc["light"].fmt()} in process, '
          f'{t["light"].fmt()} wall  [torch-free; no peer: the stack is imported on first '
          'use, as in the line above]', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
