"""lowlight_mm.utils.stage_runner: dependency order, at most `jobs` at once, failures."""
import threading
import time

import pytest

from lowlight_mm.utils.stage_runner import check_needs, run_stages


class Recorder:
    """Stages that log their start and end; `hold` ones wait until released."""

    def __init__(self, hold=(), fail=()):
        self.events, self.lock = [], threading.Lock()
        self.hold = {s: threading.Event() for s in hold}
        self.fail = set(fail)

    def __call__(self, stage):
        with self.lock:
            self.events.append(('start', stage))
        if stage in self.hold:
            assert self.hold[stage].wait(5), f'{stage} never released'
        else:
            time.sleep(0.01)
        with self.lock:
            self.events.append(('end', stage))
        if stage in self.fail:
            raise RuntimeError(f'{stage} broke')

    def starts(self):
        return [s for k, s in self.events if k == 'start']


def peak(events):
    live = top = 0
    for kind, _ in events:
        live += 1 if kind == 'start' else -1
        top = max(top, live)
    return top


NEEDS = dict(a=(), b=(), c=('a',), d=('b', 'c'), e=('d',))


def test_one_job_runs_in_priority_order_within_the_needs():
    rec, ended = Recorder(), []
    failures = run_stages(list(NEEDS), NEEDS, rec, jobs=1, priority=('b', 'e', 'd', 'c', 'a'),
                          on_done=lambda s, dt: ended.append(s))
    assert failures == []
    # hand-worked: b first (ready, first in priority), then a (the only ready
    # one), then c, d, e as their needs end
    assert rec.starts() == ['b', 'a', 'c', 'd', 'e'] == ended
    assert peak(rec.events) == 1


def test_two_jobs_overlap_and_never_exceed_two():
    rec = Recorder(hold=('a',))

    def on_start(stage):
        if stage == 'c':  # c needs a: it may only start once a ended
            assert ('end', 'a') in rec.events
    # b ends while a is held: with two jobs nothing else can start (c and d
    # need a), so releasing a from b's end lets the run go on.
    orig = rec.__call__

    def run(stage):
        orig(stage)
        if stage == 'b':
            rec.hold['a'].set()
    failures = run_stages(list(NEEDS), NEEDS, run, jobs=2, on_start=on_start)
    assert failures == []
    pos = {e: i for i, e in enumerate(rec.events)}
    assert pos[('start', 'b')] < pos[('end', 'a')]  # a and b overlapped
    for stage, needs in NEEDS.items():
        for n in needs:
            assert pos[('end', n)] < pos[('start', stage)], (n, stage)
    assert peak(rec.events) == 2


def test_a_need_outside_the_run_counts_as_met():
    rec = Recorder()
    assert run_stages(['c', 'e'], NEEDS, rec, jobs=2) == []
    assert rec.starts() == ['c', 'e']  # e waits for nothing here: d is not in the run


def test_a_failure_stops_new_starts_and_lets_the_running_end():
    rec = Recorder(hold=('a',), fail=('b',))

    def run(stage):
        if stage == 'b':
            try:
                rec(stage)
            finally:
                rec.hold['a'].set()  # a is still running when b fails
        else:
            rec(stage)
    failures = run_stages(list(NEEDS), NEEDS, run, jobs=2, priority=('a', 'b'))
    assert [(s, str(e)) for s, e in failures] == [('b', 'b broke')]
    assert ('end', 'a') in rec.events  # let end
    assert rec.starts() == ['a', 'b']  # c was ready after a, but nothing new starts


def test_every_failure_is_returned():
    rec = Recorder(fail=('a', 'b'))
    failures = run_stages(['a', 'b'], NEEDS, rec, jobs=2)
    assert sorted(s for s, _ in failures) == ['a', 'b']


def test_on_done_gets_the_stage_seconds():
    got = {}
    run_stages(['a'], NEEDS, lambda s: time.sleep(0.2), on_done=lambda s, dt: got.update({s: dt}))
    assert 0.2 <= got['a'] < 2.0


@pytest.mark.parametrize('needs, match', [
    (dict(a=('b',), b=('a',)), 'circle'),
    (dict(a=()), 'no needs given'),
])
def test_impossible_needs_are_refused_before_anything_runs(needs, match):
    ran = []
    with pytest.raises(ValueError, match=match):
        run_stages(['a', 'b'], needs, ran.append)
    assert ran == []
    with pytest.raises(ValueError, match=match):
        check_needs(['a', 'b'], needs)


def test_jobs_must_be_positive():
    with pytest.raises(ValueError, match='jobs must be >= 1'):
        run_stages(['a'], NEEDS, print, jobs=0)
