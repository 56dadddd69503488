import numpy as np
import pytest

from learning.preprocessing import prepare
from tests.learning.toy import SCHEMA, make_set

S = 100  # samples per demonstration: half the default 200 keeps fits under a second


@pytest.fixture(scope="session")
def toy_train():
    return prepare(make_set([0.3, 0.5], seed=0), SCHEMA, n_samples=S, speed_threshold=None)


@pytest.fixture(scope="session")
def toy_middle():
    return prepare(make_set([0.4], seed=1), SCHEMA, n_samples=S, speed_threshold=None)


def mae_per_context(model, data, cols):
    """MAE of the reproduction vs the mean of the demos, per context, on columns ``cols``."""
    out = []
    for g in data.context_groups():
        ref = data.x[g].mean(axis=0)
        rep = model.reproduce(data.contexts[g[0]], x0=ref[0])
        out.append(float(np.abs(rep.x[:, cols] - ref[:, cols]).mean()))
    return np.array(out)
