"""``POST /api/robots``: a user's robot package is checked before it is kept.

The packages are built at test time from example-robot-data's UR5 (its URDF with
the mesh URIs rewritten into the package, and its collision STL meshes).
"""

from __future__ import annotations

import io
import re
import zipfile
from pathlib import Path

import yaml

import robots
from robots.description import robot_file, share_dir

UR5 = "ur_description/urdf/ur5_robot.urdf"
SPEC = {
    "name": "my_arm",
    "description": "a UR5 uploaded as a package",
    "urdf": {"path": "urdf/arm.urdf"},
    "frames": {"world": "universe", "base": "base_link", "hand": "tool0"},
    "posture": {"joints": {"shoulder_lift_joint": -1.2, "elbow_joint": 1.5}},
    "controller": {"scene": "velocity_qp", "solver": "qp"},
}


def ur5_files() -> dict[str, bytes]:
    """The package's files: the UR5's URDF (meshes inside the package) and its meshes."""
    text = robot_file(UR5).read_text()
    # visuals use the collision STLs too: no COLLADA conversion in these tests
    text = text.replace("/visual/", "/collision/").replace(".dae", ".stl")
    uris = sorted(set(re.findall(r'filename="(package://[^"]+)"', text)))
    files = {}
    for uri in uris:
        rel = uri.removeprefix("package://example-robot-data/robots/")
        files[f"meshes/{rel}"] = (share_dir() / "robots" / rel).read_bytes()
        text = text.replace(uri, f"package://arm/meshes/{rel}")
    files["urdf/arm.urdf"] = text.encode()
    return files


def make_zip(files: dict[str, bytes], spec: dict | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("robot.yaml", yaml.safe_dump(spec or SPEC, sort_keys=False))
        for name, data in files.items():
            z.writestr(name, data)
    return buf.getvalue()

    robots.use_user_dir(None)


def _stored(client) -> list[str]:
    folder = Path(client.app.state.studio.config.data_dir) / "robots"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def _upload(client, data: bytes):
    return client.post("/api/robots", files={"package": ("arm.zip", data, "application/zip")})


def _refused(client, data: bytes, status: int, field: str, reason: str):
    before_names, before_files = client.get("/api/robots").json(), _stored(client)
    r = _upload(client, data)
    assert r.status_code == status, r.text
    body = r.json()
    assert body["field"] == field, body
    assert re.search(reason, body["detail"]), body
    assert client.get("/api/robots").json() == before_names
    assert _stored(client) == before_files  # nothing left behind, not even the staging folder


def test_bad_packages_are_refused_and_nothing_is_stored(client):
    files = ur5_files()
    mesh = next(k for k in files if k.endswith(".stl"))

    evil = dict(files)
    evil["../outside.txt"] = b"x"
    _refused(client, make_zip(evil), 422, "package/../outside.txt", r"leaves the package")

    missing = {k: v for k, v in files.items() if k != mesh}
    _refused(client, make_zip(missing), 422, "meshes", Path(mesh).name)

    broken = dict(files)
    broken["urdf/arm.urdf"] = files["urdf/arm.urdf"][:-40]
    _refused(client, make_zip(broken), 422, "urdf", r"does not parse")

    frame = {**SPEC, "frames": {**SPEC["frames"], "hand": "flange"}}
    _refused(client, make_zip(files, frame), 422, "frames.hand", r"no frame 'flange'")

    big = dict(files)
    big["meshes/huge.stl"] = bytes(robots.package.MAX_MEMBER_BYTES + 1)
    _refused(client, make_zip(big), 413, "package/meshes/huge.stl", r"at most")

    _refused(client, b"not a zip", 422, "package", r"not a zip")
    spec_error = {**SPEC, "armature": -1}
    _refused(client, make_zip(files, spec_error), 422, "armature", r"greater than or equal")
    escape = dict(files)
    escape["urdf/arm.urdf"] = files["urdf/arm.urdf"].replace(b"package://arm/", b"package://../../")
    _refused(client, make_zip(escape), 422, "meshes", r"leaves the robot package")


def test_valid_package_is_listed_and_a_session_runs_on_it(client):
    r = _upload(client, make_zip(ur5_files()))
    assert r.status_code == 201, r.text
    out = r.json()
    assert out["name"] == "my_arm" and out["frames"] == ["world", "base", "hand"]
    assert len(out["actuated_joints"]) == 6 and not out["floating_base"]
    assert out["pose_error"] < 1e-6 and out["jacobian_error"] < 1e-6
    assert "my_arm" in client.get("/api/robots").json()
    assert _stored(client) == ["my_arm"]

    r = client.post(
        "/api/sessions",
        json={"name": "mine", "robot": "my_arm", "task_frames": ["base", "hand"]},
    )
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    r = client.put("/api/studio/session", json={"session_id": sid})
    assert r.status_code == 200, r.text
    assert client.get("/api/studio").json()["robot"] == "my_arm"

    # the same name again is a conflict, and the first package stays as it was
    again = _upload(client, make_zip(ur5_files()))
    assert again.status_code == 409, again.text
    assert _stored(client) == ["my_arm"]
