"""Run named stages in dependency order, a few at once, on a thread pool.

The demo (``tools/demo/run_demo.py``) is a chain of tool subprocesses; each
stage waits for the stages it reads from, and up to ``jobs`` run at once.
Stdlib only (:mod:`concurrent.futures`).
"""
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

__all__ = ['run_stages', 'check_needs']


def check_needs(stages, needs):
    """Check that ``stages`` can all run under ``needs``.

    Args:
        stages (Sequence[str]): the stages of this run.
        needs (dict[str, Sequence[str]]): stage -> the stages it waits for;
            a need that is not in ``stages`` is taken as met (its outputs are
            already on disk).

    Raises:
        ValueError: a stage has no ``needs`` entry, or the needs among
            ``stages`` form a circle (it names the stages on it).
    """
    chosen = set(stages)
    unknown = [s for s in stages if s not in needs]
    if unknown:
        raise ValueError(f'no needs given for stage(s) {unknown}')
    done, left = set(), [s for s in stages]
    while left:
        ready = [s for s in left if all(n in done or n not in chosen for n in needs[s])]
        if not ready:
            raise ValueError(f'the needs of {sorted(left)} form a circle: none can start')
        done.update(ready)
        left = [s for s in left if s not in done]


def run_stages(stages, needs, run, *, jobs=1, priority=None, on_start=None, on_done=None):
    """Run every stage once all of its needs in ``stages`` have finished.

    Among the stages that may start, those first in ``priority`` start first,
    at most ``jobs`` at a time. After a failure no new stage starts; those
    running are let end.

    Args:
        stages (Sequence[str]): the stages of this run.
        needs (dict[str, Sequence[str]]): see :func:`check_needs`.
        run (Callable[[str], None]): runs one stage, in a worker thread; an
            exception is that stage's failure.
        jobs (int): stages at once (>= 1).
        priority (Sequence[str], optional): start order among ready stages;
            default: the order of ``stages``. Stages it omits come last.
        on_start (Callable[[str], None], optional): called in the calling
            thread just before a stage is handed to a worker.
        on_done (Callable[[str, float], None], optional): called in the
            calling thread with a stage that ended well and its seconds, in
            the order they end.

    Returns:
        list[tuple[str, BaseException]]: the failures, in the order the
        stages ended; empty when every stage ran.

    Raises:
        ValueError: ``jobs`` < 1, or see :func:`check_needs` (before any
            stage starts).
    """
    if jobs < 1:
        raise ValueError(f'jobs must be >= 1, got {jobs}')
    stages = list(stages)
    check_needs(stages, needs)
    order = list(priority or ())
    order += [s for s in stages if s not in order]
    pending = [s for s in order if s in stages]
    chosen, done, failures, running = set(stages), set(), [], {}

    def timed(stage):
        t0 = time.perf_counter()
        run(stage)
        return time.perf_counter() - t0

    with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix='stage') as pool:
        while pending or running:
            if not failures:
                ready = [s for s in pending
                         if all(n in done or n not in chosen for n in needs[s])]
                for s in ready[:jobs - len(running)]:
                    pending.remove(s)
                    if on_start:
                        on_start(s)
                    running[pool.submit(timed, s)] = s
            elif not running:
                break
            ended, _ = wait(running, return_when=FIRST_COMPLETED)
            # In start order, so that stages ending together are told in a fixed order.
            for f in [f for f in running if f in ended]:
                s = running.pop(f)
                if f.exception() is not None:
                    failures.append((s, f.exception()))
                    continue
                done.add(s)
                if on_done:
                    on_done(s, f.result())
    return failures
