"""Benchmark: the social cost layer, against a straightforward per-cell Python loop.

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``):

* ``costmap_20m_5cm_10people``: a 20 m x 20 m grid at 5 cm (400 x 400 cells)
  with 10 people of mixed actions, speeds and headings, through
  :class:`lowlight_mm.social.SocialCostmap` (``'exact'`` convention, the
  default action profiles); peer: a Python loop over every cell and every
  person evaluating the same formula. Both outputs are checked equal first.
* ``costmap_ros_defaults``: the same people through
  :func:`lowlight_mm.social.proxemic_costmap` (ProxemicLayer at its
  defaults); peer: ProxemicLayer::updateCosts transcribed to Python (its own
  window, one cell at a time). Outputs checked equal.
* ``area_ge128_moving_2mps`` / ``area_ge128_jump``: floor area with cost
  >= 128 at the default profiles, for an unlisted action moving at 2 m/s
  (the ``'moving'`` profile) and a jumping person, against a person standing
  still (the ``'static'`` profile; ``'sit down'`` is smaller still).

Protocol, both sides alike: one warm-up call, then ``--rounds`` timed calls
for ours and ``--peer-rounds`` for the loop (it takes seconds a call), the
same input; the median and the min-max over the rounds are printed.

Usage::

    python benchmarks/bench_costmap.py
    python benchmarks/bench_costmap.py --rounds 50 --peer-rounds 1   # quick
"""
import argparse
import math
import os.path as osp
import sys
import time

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))

from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap, proxemic_costmap  # noqa
from lowlight_mm.social.profiles import ProxemicProfile  # noqa

ACTIONS = ['jump', 'pickup', 'stand up', 'drink', 'sit down', None, 'wave', 'jump', 'drink',
           'pickup']


def make_people(seed=0):
    rng = np.random.default_rng(seed)
    people = []
    for a in ACTIONS:
        speed = float(rng.choice([0.0, 0.5, 1.0, 1.5]))
        th = float(rng.uniform(-math.pi, math.pi))
        people.append(Person(float(rng.uniform(-8, 8)), float(rng.uniform(-8, 8)),
                             velocity=(speed * math.cos(th), speed * math.sin(th)), action=a,
                             prob=float(rng.uniform(0.3, 1.0)) if a else None))
    return people


def peer_full_grid(people, layer, grid):
    """Every cell, every person, the formula in plain Python."""
    out = np.zeros(grid.shape, np.uint8)
    res = grid.resolution
    for p in people:
        vx, vy = p.velocity
        speed = math.hypot(vx, vy)
        th = math.atan2(vy, vx) if p.heading is None else p.heading
        prof = layer.profile_of(p, speed)
        var_f = prof.front * (1 + speed * prof.factor)
        c, s = math.cos(th), math.sin(th)
        for j in range(grid.height):
            y = grid.origin_y + (j + 0.5) * res - p.y
            for i in range(grid.width):
                x = grid.origin_x + (i + 0.5) * res - p.x
                along, across = x * c + y * s, y * c - x * s
                varx = var_f if along > 0 else prof.rear
                a = prof.amplitude * math.exp(-(along * along / (2 * varx)
                                                + across * across / (2 * prof.side)))
                v = int(a) if a >= layer.cutoff else 0
                if prof.lethal_radius and x * x + y * y <= prof.lethal_radius ** 2:
                    v = 254
                if v > out[j, i]:
                    out[j, i] = v
    return out


def peer_ros_loop(people, grid, amp=77.0, covar=0.25, fac=5.0, cutoff=10.0):
    """ProxemicLayer::updateCosts in Python: its window, one cell at a time."""
    out = np.zeros(grid.shape, np.uint8)
    res = grid.resolution
    rad = lambda var: math.sqrt(-2 * var * math.log(cutoff / amp))  # noqa: E731
    for p in people:
        vx, vy = p.velocity
        angle, mag = math.atan2(vy, vx), math.hypot(vx, vy)
        factor = 1 + mag * fac
        base, point = rad(covar), rad(covar * factor)
        n = max(1, int((base + point) / res))
        oy = p.y - base if math.sin(angle) > 0 else p.y + (point - base) * math.sin(angle) - base
        ox = p.x - base if math.cos(angle) >= 0 else p.x + (point - base) * math.cos(angle) - base
        dx, dy = int((ox - grid.origin_x) / res), int((oy - grid.origin_y) / res)
        for i in range(max(0, -dx), min(n, grid.width - dx)):
            for j in range(max(0, -dy), min(n, grid.height - dy)):
                x, y = ox + res / 2 + i * res - p.x, oy + res / 2 + j * res - p.y
                d = math.atan2(y, x) - angle
                d = (d + math.pi) % (2 * math.pi) - math.pi
                if abs(d) < math.pi / 2:
                    mx, my = x * math.cos(angle) + y * math.sin(angle), \
                        y * math.cos(angle) - x * math.sin(angle)
                    a = amp * math.exp(-(mx * mx / (2 * covar * factor) + my * my / (2 * covar)))
                else:
                    a = amp * math.exp(-(x * x + y * y) / (2 * covar))
                if a >= cutoff and int(a) > out[j + dy, i + dx]:
                    out[j + dy, i + dx] = int(a)
    return out


def timed(fn, rounds):
    fn()  # warm-up
    ts = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def fmt(ts, unit=1e3, u='ms'):
    return (f'{np.median(ts) * unit:.3g} {u} (min-max {ts.min() * unit:.3g}-'
            f'{ts.max() * unit:.3g}, n={len(ts)})')


def area_ge(cost, grid, level=128):
    graded = (cost >= level) & (cost <= 252)
    return float((graded | (cost == 254)).sum()) * grid.resolution ** 2


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=200, help='timed calls of ours')
    ap.add_argument('--peer-rounds', type=int, default=3, help='timed calls of the loop')
    args = ap.parse_args(argv)

    grid = GridSpec(0.05, -10.0, -10.0, 400, 400)
    people = make_people()
    exact = SocialCostmap(convention='exact')
    ros_conv = SocialCostmap()

    ref = peer_full_grid(people, exact, grid)
    assert np.array_equal(exact(people, grid), ref), 'ours and the loop disagree'
    t_ours = timed(lambda: exact(people, grid), args.rounds)
    t_ros = timed(lambda: ros_conv(people, grid), args.rounds)
    t_peer = timed(lambda: peer_full_grid(people, exact, grid), args.peer_rounds)
    print(f'costmap_20m_5cm_10people: ours {fmt(t_ours)}, peer (per-cell loop, full grid) '
          f'{fmt(t_peer)}, ratio {np.median(t_peer) / np.median(t_ours):.0f}x '
          f'[ours with convention=ros: {fmt(t_ros)}]')

    ref = peer_ros_loop(people, grid)
    assert np.array_equal(proxemic_costmap(people, grid), ref), 'ours and ProxemicLayer disagree'
    t_ours = timed(lambda: proxemic_costmap(people, grid), args.rounds)
    t_peer = timed(lambda: peer_ros_loop(people, grid), args.peer_rounds)
    print(f'costmap_ros_defaults: ours {fmt(t_ours)}, peer (ProxemicLayer loop in Python) '
          f'{fmt(t_peer)}, ratio {np.median(t_peer) / np.median(t_ours):.0f}x')

    g = GridSpec(0.02, -6.0, -6.0, 600, 600)
    still = area_ge(exact([Person(0.0, 0.0, action='wave', prob=1.0)], g), g)
    sit = area_ge(exact([Person(0.0, 0.0, action='sit down', prob=1.0)], g), g)
    moving = area_ge(exact([Person(-3.0, 0.0, velocity=(2.0, 0.0), action='wave', prob=1.0)],
                           g), g)
    jump = area_ge(exact([Person(0.0, 0.0, action='jump', prob=1.0)], g), g)
    print(f'area_ge128_moving_2mps: ours {moving:.2f} m^2, peer (standing still) {still:.2f} m^2, '
          f'ratio {moving / still:.1f} [sit down {sit:.2f} m^2]')
    print(f'area_ge128_jump: ours {jump:.2f} m^2, peer (standing still) {still:.2f} m^2, '
          f'ratio {jump / still:.1f}')
    ros = SocialCostmap(ProxemicProfile(77, 0.25, 0.25, 0.25, 5), convention='exact')
    print('note: ProxemicLayer defaults peak at 77 < 128, so their area >= 128 is '
          f'{area_ge(ros([Person(0, 0, velocity=(2.0, 0.0))], g), g):.2f} m^2 at any speed')


if __name__ == '__main__':
    main()
