"""The demonstration cache key: a hash of a family's parameters and of the code that
performs it, so that a change to either never reads stale demonstrations."""

from __future__ import annotations

from learning.demonstrator import cache, family


def test_the_key_is_stable_and_differs_between_families():
    assert cache.family_key("rotate_object") == cache.family_key(family("rotate_object"))
    assert len({cache.family_key(n) for n in ("rotate_object", "hrc_carry", "assembly")}) == 3


def test_changing_a_parameter_changes_the_key():
    base = cache.family_key("rotate_object")
    for name, value in (
        ("contexts", {**family("rotate_object").contexts, "R99": {"width": 0.3}}),
        ("posture", {**family("rotate_object").posture, "left_panda_joint1": 0.123}),
        ("robot_name", "panda"),
    ):
        fam = family("rotate_object")
        setattr(fam, name, value)
        assert cache.family_key(fam) != base, name
    # text shown to users only does not regenerate anything
    fam = family("rotate_object")
    fam.descriptions = {"R11": "another wording"}
    assert cache.family_key(fam) == base


def test_the_code_is_the_demonstrator_and_what_it_calls_in_wbc_and_robots():
    dual = cache.code_modules(["learning.demonstrator.dual_arm", "learning.demonstrator.runner"])
    for module in (
        "learning.demonstrator.teacher",
        "learning.recorder",
        "wbc.scenes.velocity_qp",
        "wbc.solvers.qp",
        "wbc.robot_model",
        "robots.catalog",
    ):
        assert module in dual
    assert not any(m.split(".")[0] in {"server", "sessions", "web"} for m in dual)
    humanoid = cache.code_modules(["learning.demonstrator.humanoid"])
    assert {"wbc.scenes.acceleration_tsid", "wbc.torque_loop"} <= set(humanoid)


def test_code_digest_ignores_comments_and_docstrings_only():
    code = 'def f(x):\n    """Doc."""\n    return x + 1\n'
    same = 'def f(x):  # why\n    """Other doc."""\n\n    return x + 1\n'
    other = 'def f(x):\n    """Doc."""\n    return x + 2\n'
    assert cache.source_digest(code) == cache.source_digest(same)
    assert cache.source_digest(code) != cache.source_digest(other)


def test_files_live_under_the_key(tmp_path, monkeypatch):
    monkeypatch.setenv("WBC_STUDIO_DEMO_CACHE", str(tmp_path))
    key = cache.family_key("assembly")
    assert cache.cache_dir("assembly") == tmp_path / "demonstrations" / "assembly" / key


def test_a_robot_spec_file_is_part_of_the_key(tmp_path, monkeypatch):
    """Editing a robot's YAML (a posture, a task weighting) gives a new key."""
    import importlib.util
    import shutil
    from pathlib import Path

    origin = Path(importlib.util.find_spec("robots").origin).parent
    digests = cache._robot_data_digests()
    assert "robots/specs/dual_panda.yaml" in digests
    assert "robots/specs/so_arm.yaml" in digests

    copy = tmp_path / "robots"
    shutil.copytree(origin, copy, ignore=shutil.ignore_patterns("__pycache__"))
    spec_file = copy / "specs" / "dual_panda.yaml"
    spec_file.write_text(spec_file.read_text() + "\n# a comment is a byte change too\n")

    class _Spec:
        origin = str(copy / "__init__.py")

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        cache.importlib.util,
        "find_spec",
        lambda name, *a: _Spec if name == "robots" else real_find_spec(name, *a),
    )
    changed = cache._robot_data_digests()
    assert changed["robots/specs/dual_panda.yaml"] != digests["robots/specs/dual_panda.yaml"]
    assert {k: v for k, v in changed.items() if "dual_panda" not in k} == {
        k: v for k, v in digests.items() if "dual_panda" not in k
    }
    cache._code_digest.cache_clear()
    edited = cache.family_key("rotate_object")
    monkeypatch.undo()
    cache._code_digest.cache_clear()
    assert edited != cache.family_key("rotate_object")
