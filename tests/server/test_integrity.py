"""Stored files are checked against their SHA-256: a damaged or missing file is named."""

import io
import json
import zipfile

import pytest
from studio_helpers import client_fixture

from sessions import SessionStore, import_session

client = client_fixture()


def _damage(client, sid, demo, how):
    path = client.app.state.studio.store.session_dir(sid) / demo["file"]
    if how == "missing":
        path.unlink()
    else:
        data = bytearray(path.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)  # 64 bytes zeroed
        path.write_bytes(bytes(data))


@pytest.mark.parametrize("how", ["flipped", "missing"])
def test_a_damaged_demonstration_is_named_never_served(client, how, tmp_path):
    sid = client.get("/api/sessions").json()[0]["id"]
    demos = client.get(f"/api/sessions/{sid}/demonstrations").json()
    demo = demos[0 if how == "flipped" else 1]
    _damage(client, sid, demo, how)
    for params in ({}, {"format": "parquet"}):
        r = client.get(f"/api/sessions/{sid}/demonstrations/{demo['id']}", params=params)
        assert r.status_code == 409 and demo["id"] in r.json()["detail"], r.text
        assert ("SHA-256" if how == "flipped" else "missing") in r.json()["detail"]
    r = client.post(f"/api/sessions/{sid}/models/fit", json={})
    assert r.status_code == 409 and demo["id"] in r.json()["detail"], r.text
    # the export leaves it out, says so, and imports again
    r = client.get(f"/api/sessions/{sid}/export")
    assert r.status_code == 200, r.text
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        manifest = json.loads(zf.read("manifest.json"))
    assert demo["id"] in {d["id"] for d in manifest["damaged"]}
    assert demo["id"] not in {d["id"] for d in manifest["demonstrations"]}
    n_good = len(manifest["demonstrations"])
    fresh = SessionStore(tmp_path)
    info = import_session(fresh, r.content, known_robots=lambda name: True)
    assert len(fresh.list_demonstrations(info.id)) == n_good
    for d in fresh.list_demonstrations(info.id):
        fresh.verify_file(info.id, d)
