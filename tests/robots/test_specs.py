"""Robot spec files: the five robots built from their files equal the hand-written models.

``fingerprints.json`` was written by the Python definitions the files replaced
(``python -m tests.robots.fingerprint`` at that commit); names, frames, inertias and
limits must be equal, MuJoCo site poses within 1e-12.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import robots
from robots.spec import RobotSpecError, parse_spec, read_spec

from .fingerprint import ROBOTS, STORED, fingerprint

STORED_FP = json.loads(STORED.read_text())


def _compare(new, old, path=""):
    """Return the paths where ``new`` and ``old`` differ (numbers to 1e-12)."""
    if isinstance(old, dict):
        if set(new) != set(old):
            return [f"{path}: keys {sorted(set(new) ^ set(old))}"]
        return [d for k in old for d in _compare(new[k], old[k], f"{path}.{k}")]
    if isinstance(old, list):
        if len(new) != len(old):
            return [f"{path}: length {len(new)} != {len(old)}"]
        return [
            d
            for i, (a, b) in enumerate(zip(new, old, strict=True))
            for d in _compare(a, b, f"{path}[{i}]")
        ]
    if isinstance(old, float) or isinstance(new, float):
        a, b = float(new), float(old)
        if np.isinf(a) or np.isinf(b):
            return [] if a == b else [f"{path}: {a} != {b}"]
        return [] if abs(a - b) <= 1e-12 else [f"{path}: {a} != {b}"]
    return [] if new == old else [f"{path}: {new!r} != {old!r}"]


@pytest.mark.parametrize("name", ROBOTS)
def test_spec_file_builds_the_stored_model(robot_cache, name):
    robot = robot_cache(name)
    assert robots.catalog.spec_path(name).suffix == ".yaml"
    new = json.loads(json.dumps(fingerprint(robot)))
    diffs = _compare(new, STORED_FP[name])
    assert not diffs, diffs[:10]


def test_every_shipped_spec_names_a_known_scene_and_solver():
    from wbc.scenes import SCENES
    from wbc.solvers import SOLVERS

    for name in robots.names():
        spec = robots.robot_spec(name)
        assert spec.name == name
        assert spec.controller.scene in SCENES, name
        assert spec.controller.solver in SOLVERS, name


BASE = {
    "name": "arm",
    "urdf": {"example_robot_data": "panda_description/urdf/panda.urdf"},
    "frames": {"world": "universe", "hand": "panda_hand_tcp"},
}


@pytest.mark.parametrize(
    "change, field",
    [
        ({"name": "../evil"}, "name"),
        ({"urdf": {}}, "urdf"),
        ({"frames": {}}, "frames"),
        ({"armature": -1.0}, "armature"),
        ({"contacts": {"sole": {"half_size": [0.1, -0.1]}}}, "contacts.sole.half_size.1"),
        ({"gains": {"kp": "stiff"}}, "gains.kp"),
        ({"colour": "red"}, "colour"),
        ({"driven_frames": ["foot"]}, "driven_frames"),
        ({"driven_tasks": {"foot": {"weights": [1, 1, 1, 1, 1, 1]}}}, "driven_tasks"),
        ({"driven_tasks": {"hand": {"weights": [1, 1, 1]}}}, "driven_tasks.hand.weights"),
        ({"driven_tasks": {"hand": {"weights": [0, 0, 0, 1, 1, 1]}}}, "driven_tasks.hand.weights"),
        (
            {"driven_tasks": {"hand": {"weights": [1] * 6, "ref_frame": "elbow"}}},
            "driven_tasks.hand.ref_frame",
        ),
        ({"posture": {"joints": {"panda_joint1": "up"}}}, "posture.joints.panda_joint1"),
    ],
)
def test_invalid_spec_names_the_field(change, field):
    with pytest.raises(RobotSpecError) as err:
        parse_spec({**BASE, **change})
    assert err.value.field == field
    assert str(err.value).startswith(f"{field}: " if field else "")


@pytest.mark.parametrize(
    "change, field",
    [
        ({"frames": {"hand": "panda_nose"}}, "frames.hand"),
        ({"posture": {"joints": {"elbow": 1.0}}}, "posture.joints.elbow"),
        ({"offset_frames": {"tip": {"link": "nowhere"}}}, "offset_frames.tip.link"),
        (
            {"urdf": {"example_robot_data": "panda_description/urdf/nope.urdf"}},
            "urdf.example_robot_data",
        ),
        ({"collision": {"avoid_links": ["universe"]}}, "collision.avoid_links"),
    ],
)
def test_spec_naming_what_the_description_lacks_names_the_field(tmp_path, change, field):
    from robots.build import build_robot

    with pytest.raises(RobotSpecError) as err:
        build_robot(parse_spec({**BASE, **change}), tmp_path, tmp_path / "cache")
    assert err.value.field == field


def test_yaml_syntax_error_is_reported(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(RobotSpecError, match="bad.yaml is not valid YAML"):
        read_spec(bad)
