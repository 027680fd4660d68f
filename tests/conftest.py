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


@pytest.fixture
def same_episodes():
    """A check that a contact outline (to, co) of a contact-area signal (t, c) keeps the signal's
    contact episodes, their peaks and its voiced stretches (synth.measures.analysis)."""
    from synth.measures import analysis

    def check(to, co, t, c):
        for got, want in zip(analysis.contact_episodes(to, co, with_peaks=True),
                             analysis.contact_episodes(t, c, with_peaks=True)):  # fmt: skip
            np.testing.assert_array_equal(got, want)
        assert analysis.voiced_stretches(to, co) == analysis.voiced_stretches(t, c)

    return check


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of one local Dask cluster of two worker processes, shared by the tests that
    run experiments on Dask end to end (``--scheduler ADDRESS``) instead of each starting its own."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      preload=["synth.sweep._dask_preload"]) as cluster:  # fmt: skip
        yield cluster.scheduler_address
