"""Pytest plugin: a run with a skipped test fails, unless the skip is the GPU one.

A test that skips is a test that cannot fail, and a missing peer library
(``pytest.importorskip('skimage.filters')``) turns a comparison test into a
silent skip. The only skip allowed is a test marked ``@pytest.mark.gpu`` on a
machine without CUDA: the plugin itself skips such a test with the reason
:data:`GPU_REASON`. Any other skip (``pytest.skip``, ``skipif``,
``importorskip``, at test or at module level) is listed in the terminal summary
and turns a passing run's exit status into 1 (``TESTS_FAILED``). So does an
xfail, expected to fail or passing unexpectedly (``@pytest.mark.xfail``,
``pytest.xfail``): its outcome is not counted either, a skip by another name.

Loaded by ``tests/conftest.py`` through ``pytest_plugins``.
"""
import pytest

GPU_REASON = 'needs a CUDA GPU'


def _cuda_available():
    # torch only when a gpu-marked test is set up, so pure test runs stay light.
    try:
        import torch
    except ImportError:
        return False
    return torch.cuda.is_available()


def _skip_reason(report):
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        reason = str(longrepr[2])
    else:
        reason = str(longrepr)
    return reason[len('Skipped: '):] if reason.startswith('Skipped: ') else reason


class _SkipPolicy:
    """Records every skip of a session that is not an allowed GPU skip."""

    def __init__(self):
        self.bad = []  # (node id, skip reason)

    def _record(self, report):
        xfail = getattr(report, 'wasxfail', None)
        if xfail is not None:  # xfailed (reported as skipped) or xpassed (as passed)
            self.bad.append((report.nodeid, f'xfail{": " + xfail if xfail else ""}'))
            return
        if not report.skipped:
            return
        reason = _skip_reason(report)
        # Collection reports carry no keywords: a module-level skip is never allowed.
        keywords = getattr(report, 'keywords', None) or {}
        if 'gpu' in keywords and reason.startswith(GPU_REASON):
            return
        self.bad.append((report.nodeid or '<collection>', reason))

    def pytest_runtest_logreport(self, report):
        self._record(report)

    def pytest_collectreport(self, report):
        self._record(report)

    def pytest_sessionfinish(self, session):
        if self.bad and session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED

    def pytest_terminal_summary(self, terminalreporter):
        if not self.bad:
            return
        terminalreporter.section('skips that fail the run', sep='=', red=True, bold=True)
        for nodeid, reason in self.bad:
            terminalreporter.line(f'{nodeid}: {reason}')
        terminalreporter.line(
            f'{len(self.bad)} skip(s) or xfail(s) other than a @pytest.mark.gpu test without CUDA '
            f'("{GPU_REASON}"): install what the test needs (requirements/tests.txt) '
            'or make it run.')


def pytest_configure(config):
    config.addinivalue_line(
        'markers', f'gpu: runs on CUDA; on a machine without it, skipped with '
        f'the reason "{GPU_REASON}" (the only skip the suite allows)')
    config.pluginmanager.register(_SkipPolicy(), 'lowlight_mm_skip_policy')


def pytest_runtest_setup(item):
    if item.get_closest_marker('gpu') is not None and not _cuda_available():
        pytest.skip(GPU_REASON)
