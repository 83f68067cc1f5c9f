"""The statistics of the samples: ranks and correlations against scipy's."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from workbench.solver.analysis.statistics import average_ranks, rank_correlation


def test_average_ranks_are_scipys_rankdata_ties_and_nan_included():
    from scipy.stats import rankdata

    rng = np.random.default_rng(5)
    for x in (
        rng.normal(size=40),
        rng.integers(0, 5, size=40).astype(float),  # many ties
        np.array([2.0, 2.0, 2.0]),
        np.array([1.0]),
        np.array([3.0, -0.0, 0.0, 1.0]),
    ):
        assert np.array_equal(average_ranks(x), rankdata(x))
    assert np.isnan(average_ranks([1.0, np.nan, 2.0])).all()
    assert np.isnan(rankdata([1.0, np.nan, 2.0])).all()
    # ties in one of the samples: the correlation is spearmanr's
    x, y = [1.0, 2.0, 2.0, 3.0, 5.0], [0.5, 0.1, 0.9, 0.9, 2.0]
    assert rank_correlation(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-14)
    assert rank_correlation([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]) is None
