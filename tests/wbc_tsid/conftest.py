"""TSID tests: single-threaded BLAS, as in a control loop.

The problems are small (≤ 76 variables); on the shared 2-core machine a
multi-threaded OpenBLAS turns each SVD of the least-squares fallback from about
1 ms into 100 ms or more.
"""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(scope="module", autouse=True)
def _single_threaded_blas():
    with threadpool_limits(limits=1, user_api="blas"):
        yield
