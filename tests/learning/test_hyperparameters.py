"""Hyper-parameter constraints: every default and preset passes, bad values are named."""

import inspect
import math

import pytest

from learning.models.gmr_policy import GMRPolicy
from learning.models.hyperparameters import (
    HyperparameterError,
    check_hyperparameters,
    describe_hyperparameters,
)
from learning.models.presets import GMR_DEFAULTS, PROMP_DEFAULTS, REPRODUCTION
from learning.models.promp import ProMPPolicy


@pytest.mark.parametrize("cls", [GMRPolicy, ProMPPolicy])
def test_every_hyperparameter_has_a_constraint_its_default_meets(cls):
    params = cls().get_params()
    assert set(cls._parameter_constraints) == set(params)
    assert check_hyperparameters(cls, params) == params


@pytest.mark.parametrize(
    ("cls", "preset"),
    [(GMRPolicy, GMR_DEFAULTS), (GMRPolicy, REPRODUCTION), (ProMPPolicy, PROMP_DEFAULTS)],
)
def test_the_studio_presets_pass(cls, preset):
    assert check_hyperparameters(cls, preset) == preset


@pytest.mark.parametrize(
    ("cls", "params", "name", "words"),
    [
        (GMRPolicy, {"n_components": -3}, "n_components", "range [1, inf)"),
        (GMRPolicy, {"n_components": True}, "n_components", "a number"),
        (GMRPolicy, {"n_components": 2.0}, "n_components", "an int"),
        (GMRPolicy, {"reg_covar": math.nan}, "reg_covar", "finite"),
        (GMRPolicy, {"tol": math.inf}, "tol", "finite"),
        (GMRPolicy, {"attractor_onset": 1.01}, "attractor_onset", "[0.0, 1.0]"),
        (GMRPolicy, {"factorize": "arm"}, "factorize", "'pair'"),
        (GMRPolicy, {"random_state": -1}, "random_state", "range"),
        (GMRPolicy, {"weight_concentration_prior": 0.0}, "weight_concentration_prior", "(0"),
        (GMRPolicy, {"n_basis": 3}, "n_basis", "not a hyper-parameter of gmr"),
        (ProMPPolicy, {"width": -0.1}, "width", "range"),
        (ProMPPolicy, {"condition_start": 1}, "condition_start", "bool"),
    ],
)
def test_a_bad_value_is_named(cls, params, name, words):
    with pytest.raises(HyperparameterError) as err:
        check_hyperparameters(cls, params)
    assert err.value.name == name and words in err.value.reason, err.value.reason


def test_nullable_values_pass():
    check_hyperparameters(GMRPolicy, {"weight_concentration_prior": None, "random_state": None})
    check_hyperparameters(ProMPPolicy, {"width": None})


def test_the_description_follows_the_constructor_and_the_docstring():
    rows = describe_hyperparameters(GMRPolicy, GMR_DEFAULTS)
    assert [r["name"] for r in rows] == list(inspect.signature(GMRPolicy.__init__).parameters)[1:]
    by = {r["name"]: r for r in rows}
    assert by["n_components"]["default"] == GMR_DEFAULTS["n_components"]
    assert by["tol"]["default"] == GMRPolicy().tol  # not in the presets: the class default
    assert (by["n_components"]["type"], by["n_components"]["low"]) == ("integer", 1)
    assert by["attractor_onset"]["closed"] == "both" and by["attractor_onset"]["high"] == 1
    assert by["mode"] == {**by["mode"], "type": "choice", "options": ["autonomous", "time"]}
    assert by["weight_concentration_prior"]["nullable"]
    assert by["n_components"]["description"].startswith("upper bound K")
    assert all(r["description"] for r in rows)
