"""Model file versions: the shipped example loads, version-1 files migrate exactly."""

import io
import json
import zipfile

import numpy as np
import pytest

from learning import persistence
from learning.models.gmr_policy import goal_features
from server.studio import example_archives


@pytest.fixture(scope="module")
def example_npz(tmp_path_factory):
    archive = next(p for p in example_archives() if p.name == "rotate_object.wbcs")
    with zipfile.ZipFile(archive) as z:
        name = next(n for n in z.namelist() if n.startswith("models/"))
        data = z.read(name)
    path = tmp_path_factory.mktemp("example") / "model.npz"
    path.write_bytes(data)
    return path


def _read(path):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(arrays.pop("__meta__").tobytes())
    header.pop("checksum")
    return arrays, header


def _write(path, arrays, header):
    header = dict(header)
    header["checksum"] = persistence._checksum(header, arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays, __meta__=np.frombuffer(json.dumps(header).encode(), np.uint8))
    path.write_bytes(buf.getvalue())
    return path


def test_shipped_example_loads_and_round_trips_at_the_current_version(example_npz, tmp_path):
    model = persistence.load(example_npz)
    context = {v.name: _middle(v) for v in model.schema_.variables}
    saved = persistence.save(model, tmp_path / "again.npz")
    assert _read(saved)[1]["version"] == persistence.VERSION == 2
    again = persistence.load(saved)
    np.testing.assert_array_equal(again.predict_goal(context), model.predict_goal(context))
    assert again.get_params() == model.get_params()


def _middle(variable):
    if variable.kind == "real":
        return 0.5 * sum(variable.range)
    return variable.categories[0]


def test_version_1_linear_goal_regression_migrates_to_the_same_prediction(example_npz, tmp_path):
    arrays, header = _read(example_npz)
    c = header["state"]["context_dim"]
    # A version-1 file from before the interaction features: 1 + C rows, no phase_weight.
    for name in ("goal_coef_", "start_coef_"):
        arrays[name] = arrays[name][: 1 + c]
    for name in ("phase_weight", "phase_input", "factorize", "context_metric"):
        header["params"].pop(name, None)
    header["version"] = 1
    model = persistence.load(_write(tmp_path / "v1.npz", arrays, header))
    assert model.phase_weight == 0.0  # fitted before phase localization existed
    assert (model.phase_input, model.factorize, model.context_metric) == (False, "joint", "zscore")
    assert model.goal_coef_.shape[0] == 1 + c + c * (c + 1) // 2
    rng = np.random.default_rng(0)
    for _ in range(5):
        context = {v.name: _random(v, rng) for v in model.schema_.variables}
        zk = model._z_kappa(model.encode_context(context))
        linear = arrays["goal_coef_"][0] + zk @ arrays["goal_coef_"][1:]
        np.testing.assert_allclose(model.predict_goal(context), linear, rtol=0, atol=1e-12)
        # the migrated coefficients on the full feature vector give the same numbers
        full = model.goal_coef_[0] + goal_features(zk) @ model.goal_coef_[1:]
        np.testing.assert_allclose(full, linear, rtol=0, atol=1e-12)


def _random(variable, rng):
    if variable.kind == "real":
        return float(rng.uniform(*variable.range))
    return variable.categories[int(rng.integers(len(variable.categories)))]


def test_version_1_with_a_shape_of_neither_layout_is_refused(example_npz, tmp_path):
    arrays, header = _read(example_npz)
    arrays["goal_coef_"] = arrays["goal_coef_"][:3]
    header["version"] = 1
    with pytest.raises(persistence.ModelFileError, match="goal_coef_: shape"):
        persistence.load(_write(tmp_path / "bad.npz", arrays, header))


def test_a_newer_version_is_refused_with_the_version_named(example_npz, tmp_path):
    arrays, header = _read(example_npz)
    header["version"] = 3
    with pytest.raises(persistence.ModelFileError, match="unsupported version 3"):
        persistence.load(_write(tmp_path / "v3.npz", arrays, header))
