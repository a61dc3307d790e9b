"""Suite-wide fixtures."""
import copy
import os

import pytest

from lowlight_mm.social.dds import loopback_config

# Every DDS participant a test starts, in this process or in a child it spawns, stays
# on 127.0.0.1 (no multicast, peers at 127.0.0.1 only); set here once for the whole run,
# not in the DDS test modules (a child process they start gets the same text).
os.environ['CYCLONEDDS_URI'] = loopback_config()

# skip_policy: a skip other than the GPU one fails the run (see tests/skip_policy.py);
# pytester: to test that plugin (tests/test_skip_policy.py).
pytest_plugins = ['pytester', 'skip_policy']


@pytest.fixture(autouse=True)
def _restore_default_scope():
    """Undo any mmengine default-scope change a test makes.

    Tests build from the mmpose and the mmaction registries in one process; a
    scope left current by one (init_default_scope, a Runner) would make the
    next resolve type names in the wrong registry. This is the snapshot and
    restore that mmengine's own DefaultScope.overwrite_default_scope does.
    """
    from mmengine.registry import DefaultScope
    saved = copy.copy(DefaultScope._instance_dict)
    yield
    DefaultScope._instance_dict = saved


@pytest.fixture(autouse=True)
def _reopen_mmengine_log_streams():
    """Point mmengine loggers whose stream is closed back at the current stdout.

    An MMLogger binds ``sys.stdout`` when it is made. Made inside a test that
    uses ``capsys``, that is the test's capture buffer, closed when the test
    ends; a later log line through it (mmengine's default-scope warning, say)
    makes Python's logging print a "--- Logging error ---" traceback on the
    stderr of whichever test is running, whose one-line error checks then fail.
    """
    import logging
    import sys
    from mmengine.logging import MMLogger
    for logger in list(MMLogger._instance_dict.values()):
        for h in logger.handlers:
            if type(h) is logging.StreamHandler and getattr(h.stream, 'closed', False):
                h.stream = sys.stdout  # not setStream(): it flushes the closed one
    yield


@pytest.fixture(autouse=True, scope='module')
def _restore_default_scope_after_module():
    """The same for module-scoped fixtures: ``init_model`` & co. set a scope there,
    before any test's own snapshot, and it would outlive the module."""
    from mmengine.registry import DefaultScope
    saved = copy.copy(DefaultScope._instance_dict)
    yield
    DefaultScope._instance_dict = saved


def pytest_collection_modifyitems(items):
    """Run the ``slow`` tests first (a stable sort: the rest keep their order).

    ``make test`` runs the suite on two xdist workers, whose load scheduler hands
    the first tests out round robin. The few slow tests (training through tools/,
    minutes each) then start at once on both workers instead of piling up behind
    each other at the end of the collection, where tools/ sorts. Every worker
    collects and sorts the same way, as xdist requires.
    """
    items.sort(key=lambda item: item.get_closest_marker('slow') is None)
