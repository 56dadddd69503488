import zipfile

import numpy as np
import pytest

from learning import persistence
from learning.models.baselines import FixedPriorities, RegressorPolicy
from learning.models.gmr_policy import GMRPolicy
from learning.models.promp import ProMPPolicy
from learning.selection import grid_search, reproduction_mae
from tests.learning.toy import SCHEMA


def test_grid_search_leave_one_context_out_in_worker_processes(toy_train):
    """4 contexts x 3 candidates = 12 folds in 2 spawn workers; the progress callback sees
    every fold, scores equal a serial recomputation (same seeds: to 1e-12), and the best
    candidate is the one with the lowest mean fold MAE."""
    calls = []
    grid = {"n_components": [1, 2], "n_basis": [6, 10]}
    res = grid_search(
        ProMPPolicy(), grid, toy_train, n_jobs=2, progress=lambda d, t, m: calls.append((d, t))
    )
    assert [c[0] for c in calls] == list(range(1, 17)) and all(c[1] == 16 for c in calls)
    means = [c["mean"] for c in res.candidates]
    assert res.best_score == min(means)
    best = res.candidates[int(np.argmin(means))]
    assert res.best_params == best["params"]
    groups = toy_train.context_groups()
    idx = np.arange(toy_train.n_demos)
    serial = ProMPPolicy(**res.best_params).fit_set(toy_train.subset(np.setdiff1d(idx, groups[0])))
    assert abs(reproduction_mae(serial, toy_train.subset(groups[0])) - best["scores"][0]) < 1e-12
    assert res.best_model is not None and res.best_model.n_basis == res.best_params["n_basis"]


def test_grid_search_rejects_unknown_parameters_and_single_context(toy_train):
    with pytest.raises(ValueError, match="n_widgets"):
        grid_search(ProMPPolicy(), {"n_widgets": [1]}, toy_train)
    with pytest.raises(ValueError, match="contexts"):
        grid_search(ProMPPolicy(), {}, toy_train.subset(toy_train.context_groups()[0]))


def test_grid_search_leave_one_demonstration_out_in_one_context(toy_train):
    """Explicit groups: one held-out demonstration per fold of a single context; each fold
    score equals the MAE of a model fitted on the other demonstrations (to 1e-12)."""
    one = toy_train.subset(toy_train.context_groups()[0][:4])
    groups = [np.array([i]) for i in range(one.n_demos)]
    res = grid_search(ProMPPolicy(), {"n_basis": [6, 10]}, one, groups=groups, refit=False)
    assert [len(c["scores"]) for c in res.candidates] == [4, 4]
    params = res.candidates[1]["params"]
    serial = ProMPPolicy(**params).fit_set(one.subset([0, 1, 3]))
    assert abs(reproduction_mae(serial, one.subset([2])) - res.candidates[1]["scores"][2]) < 1e-12
    with pytest.raises(ValueError, match="groups"):
        grid_search(ProMPPolicy(), {}, one, groups=[np.array([0]), np.array([9])])


@pytest.fixture(scope="module")
def fitted(toy_train):
    return {
        "gmr": GMRPolicy(n_components=5, max_iter=100).fit(toy_train, SCHEMA),
        "gmr-relevance": GMRPolicy(n_components=5, max_iter=100, context_metric="relevance").fit(
            toy_train, SCHEMA
        ),
        "promp": ProMPPolicy().fit(toy_train, SCHEMA),
        "fixed": FixedPriorities(ProMPPolicy()).fit(toy_train, SCHEMA),
    }


@pytest.mark.parametrize("kind", ["gmr", "gmr-relevance", "promp", "fixed"])
def test_save_load_round_trip_gives_identical_reproductions(kind, fitted, toy_train, tmp_path):
    """Arrays are stored bit-exactly (npz, float64), so reproductions are equal exactly."""
    model = fitted[kind]
    path = persistence.save(model, tmp_path / f"{kind}.npz")
    loaded = persistence.load(path)
    ctx = {"width": 0.42, "direction": "ccw"}
    x0 = toy_train.x[0, 0]
    a, b = model.reproduce(ctx, x0=x0), loaded.reproduce(ctx, x0=x0)
    for name in ("x", "v", "priorities", "variance"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert (
        loaded.schema_ == SCHEMA
        and loaded.get_params(deep=False).keys() == model.get_params(deep=False).keys()
    )


def test_tampered_truncated_or_foreign_files_are_rejected(fitted, tmp_path):
    path = persistence.save(fitted["gmr"], tmp_path / "m.npz")
    raw = path.read_bytes()
    # Change one array element inside the archive, re-zipped consistently: only the
    # checksum can tell.
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["mixture.means"] = arrays["mixture.means"].copy()
    arrays["mixture.means"][0, 0] += 1e-9
    np.savez(tmp_path / "tampered.npz", **arrays)
    with pytest.raises(persistence.ModelFileError, match="checksum"):
        persistence.load(tmp_path / "tampered.npz")
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(persistence.ModelFileError, match="truncated"):
        persistence.load(tmp_path / "cut.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(persistence.ModelFileError, match="header"):
        persistence.load(tmp_path / "other.npz")
    # An object array (pickled code) is refused by allow_pickle=False.
    np.savez(
        tmp_path / "pickle.npz",
        __meta__=arrays["__meta__"],
        evil=np.array([object()], dtype=object),
    )
    with pytest.raises(persistence.ModelFileError):
        persistence.load(tmp_path / "pickle.npz")
    assert zipfile.is_zipfile(path)


def test_regressors_cannot_be_saved(toy_train, tmp_path):
    model = RegressorPolicy("dtr").fit(toy_train, SCHEMA)
    with pytest.raises(TypeError, match="cannot be saved"):
        persistence.save(model, tmp_path / "r.npz")
