import os
import sys

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture
def rng():
    """A seeded generator: every test that draws random numbers is reproducible."""
    return np.random.default_rng(440)


def pytest_collection_modifyitems(session, config, items):
    """Start the NUMBA_DISABLE_JIT twin subset (tests/test_nojit.py) as soon as it is selected, so
    that it runs on the second core beside the rest of the suite; its test waits for it."""
    if hasattr(config, "workerinput"):  # under pytest-xdist every worker collects: the test starts it itself
        return
    if any(item.nodeid.endswith("test_the_twin_tests_pass_without_the_jit") for item in items):
        import test_nojit

        config._nojit_run = test_nojit.start_subset()


def pytest_unconfigure(config):
    run = getattr(config, "_nojit_run", None)
    if run is not None and run.proc.poll() is None:
        run.proc.kill()
        run.proc.wait()
