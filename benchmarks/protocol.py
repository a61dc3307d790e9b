"""One timing protocol for every benchmark comparison (imported by benchmarks/bench_*.py).

Every contender of a comparison gets the same input, the same warm-up calls
and the same number of timed rounds. The rounds are interleaved: in each
round every contender runs once, in an order rotated from round to round, so
a slow spell of the shared machine hits all of them alike. A figure is the
median over all rounds, printed with its spread (min-max), never the best
round. The load average is printed with the figures, as other jobs share the
machine.
"""
import os
import time

import numpy as np


def load_average():
    """'load average 1/5/15 min: a b c' of this machine, or '' where unknown."""
    try:
        a, b, c = os.getloadavg()
    except OSError:
        return ''
    return f'load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} CPUs'


class Timing:
    """Seconds of each timed round of one contender, and its last result."""

    def __init__(self, name):
        self.name = name
        self.times = []
        self.result = None

    @property
    def median(self):
        return float(np.median(self.times))

    @property
    def spread(self):
        return float(np.min(self.times)), float(np.max(self.times))

    @property
    def iqr(self):
        q1, q3 = np.percentile(self.times, [25, 75])
        return float(q1), float(q3)

    def fmt(self, scale=1.0, unit='s', digits='.4g', spread='min-max'):
        """'median unit (min-max)' (or ``spread='IQR'``), times multiplied by ``scale``."""
        lo, hi = self.spread if spread == 'min-max' else self.iqr
        label = '' if spread == 'min-max' else 'IQR '
        return (f'{self.median * scale:{digits}} {unit} '
                f'({label}{lo * scale:{digits}}-{hi * scale:{digits}})')


def interleaved(contenders, rounds, warmup=1):
    """Time contenders on one protocol.

    Args:
        contenders (dict): name -> zero-argument callable (each does the whole
            work once, on the same input as the others).
        rounds (int): timed calls of each contender.
        warmup (int): untimed calls of each contender first.

    Returns:
        dict: name -> :class:`Timing` (``times`` has ``rounds`` entries).
    """
    names = list(contenders)
    out = {n: Timing(n) for n in names}
    for _ in range(warmup):
        for n in names:
            out[n].result = contenders[n]()
    for r in range(rounds):
        k = r % len(names)
        for n in names[k:] + names[:k]:
            t0 = time.perf_counter()
            res = contenders[n]()
            out[n].times.append(time.perf_counter() - t0)
            out[n].result = res
    return out


def ratio_line(name, ours, peer, scale=1.0, unit='s', higher_is_better=False, note='',
               spread='min-max'):
    """Print ``name: ours X unit (min-max), peer Y unit (min-max), ratio Z``.

    For times the ratio is peer / ours (the speed-up); with
    ``higher_is_better`` (throughputs) it is ours / peer.
    """
    r = ours.median / peer.median if higher_is_better else peer.median / ours.median
    extra = f'  [{note}]' if note else ''
    print(f'{name}: ours {ours.fmt(scale, unit, spread=spread)}, '
          f'peer {peer.fmt(scale, unit, spread=spread)}, '
          f'ratio {r:.3g}{extra}', flush=True)
    return r


def rate_line(name, ours, peer, work, unit, note=''):
    """Print throughputs ``work / time``: median (min-max) each, ratio ours / peer.

    The ratio of median throughputs is the peer's median time over ours.
    """
    def fmt(t):
        lo, hi = t.spread
        return f'{work / t.median:.3g} {unit} ({work / hi:.3g}-{work / lo:.3g})'

    r = peer.median / ours.median
    extra = f'  [{note}]' if note else ''
    print(f'{name}: ours {fmt(ours)}, peer {fmt(peer)}, ratio {r:.3g}{extra}', flush=True)
    return r


def bootstrap_ratio_ci(ours, peer, n_boot=10000, level=0.95, seed=0):
    """Percentile bootstrap CI of median(peer) / median(ours) over paired rounds.

    Rounds are resampled in pairs (round i of ours with round i of the peer),
    which keeps the pairing of the interleaved protocol.

    Returns:
        tuple[float, float]: the interval's bounds.
    """
    a, b = np.asarray(ours, float), np.asarray(peer, float)
    if a.size != b.size or a.size < 2:
        raise ValueError('need two paired sequences of at least 2 rounds')
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, (n_boot, a.size))
    ratios = np.median(b[idx], axis=1) / np.median(a[idx], axis=1)
    alpha = (1 - level) / 2
    return float(np.quantile(ratios, alpha)), float(np.quantile(ratios, 1 - alpha))


def verdict(ci):
    """'parity' when the ratio's interval covers 1, else which side is faster."""
    lo, hi = ci
    if lo <= 1.0 <= hi:
        return 'parity'
    return 'ours faster' if lo > 1.0 else 'peer faster'


__all__ = ['load_average', 'Timing', 'interleaved', 'ratio_line', 'rate_line',
           'bootstrap_ratio_ci', 'verdict']
