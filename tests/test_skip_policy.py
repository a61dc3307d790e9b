"""The skip policy (tests/skip_policy.py): only a GPU skip leaves a run green."""
import pytest

import skip_policy

PASSING = 'def test_ok():\n    assert True\n'


@pytest.fixture
def no_cuda(monkeypatch):
    # The same machine-independent answer whether or not this host has a GPU.
    monkeypatch.setattr(skip_policy, '_cuda_available', lambda: False)


def run(pytester, source):
    pytester.makepyfile(test_inner=source)
    return pytester.runpytest_inprocess('-p', 'skip_policy')


def test_plain_skip_fails_the_run(pytester, no_cuda):
    result = run(pytester, PASSING + (
        'import pytest\n'
        'def test_skipped():\n'
        '    pytest.skip("peer not installed")\n'))
    result.assert_outcomes(passed=1, skipped=1)
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.stdout.fnmatch_lines(['*skips that fail the run*',
                                 '*test_inner.py::test_skipped: peer not installed*'])


def test_gpu_skip_keeps_the_run_green(pytester, no_cuda):
    result = run(pytester, PASSING + (
        'import pytest\n'
        '@pytest.mark.gpu\n'
        'def test_cuda():\n'
        '    raise AssertionError("must not run without CUDA")\n'))
    result.assert_outcomes(passed=1, skipped=1)
    assert result.ret == pytest.ExitCode.OK
    assert 'skips that fail the run' not in result.stdout.str()


def test_gpu_marked_test_runs_where_cuda_is(pytester, monkeypatch):
    monkeypatch.setattr(skip_policy, '_cuda_available', lambda: True)
    result = run(pytester, (
        'import pytest\n'
        '@pytest.mark.gpu\n'
        'def test_cuda():\n'
        '    assert False, "ran"\n'))
    result.assert_outcomes(failed=1)


def test_gpu_reason_without_the_marker_fails_the_run(pytester, no_cuda):
    result = run(pytester, PASSING + (
        'import pytest\n'
        '@pytest.mark.skipif(True, reason="needs a CUDA GPU")\n'
        'def test_fake_gpu():\n'
        '    pass\n'))
    result.assert_outcomes(passed=1, skipped=1)
    assert result.ret == pytest.ExitCode.TESTS_FAILED


def test_gpu_marker_with_another_reason_fails_the_run(pytester, no_cuda):
    result = run(pytester, PASSING + (
        'import pytest\n'
        '@pytest.mark.gpu\n'
        '@pytest.mark.skip(reason="flaky")\n'
        'def test_cuda():\n'
        '    pass\n'))
    assert result.ret == pytest.ExitCode.TESTS_FAILED


def test_module_level_importorskip_fails_the_run(pytester, no_cuda):
    pytester.makepyfile(test_other=PASSING)
    result = run(pytester, (
        'import pytest\n'
        'pytest.importorskip("a_peer_that_is_not_installed")\n' + PASSING))
    result.assert_outcomes(passed=1, skipped=1)
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.stdout.fnmatch_lines(['*test_inner.py: *a_peer_that_is_not_installed*'])


def test_failing_run_keeps_its_status(pytester, no_cuda):
    result = run(pytester, (
        'import pytest\n'
        'def test_bad():\n'
        '    assert False\n'
        'def test_skipped():\n'
        '    pytest.skip("x")\n'))
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.assert_outcomes(failed=1, skipped=1)


@pytest.mark.parametrize('source', [
    '@pytest.mark.xfail(reason="known bug")\ndef test_x():\n    assert False\n',
    'def test_x():\n    pytest.xfail("known bug")\n',
    '@pytest.mark.xfail(reason="known bug")\ndef test_x():\n    assert True\n',
], ids=['xfailed', 'imperative', 'xpassed'])
def test_an_xfail_fails_the_run_like_a_skip(pytester, no_cuda, source):
    # An xfail (or an xpass) is a test whose failure is not counted: a skip by another name.
    result = run(pytester, PASSING + 'import pytest\n' + source)
    assert result.ret == pytest.ExitCode.TESTS_FAILED
    result.stdout.fnmatch_lines(['*skips that fail the run*', '*test_inner.py::test_x: *'])
