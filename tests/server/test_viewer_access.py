"""Issue 16: the viser scene is reachable only through the studio's checked proxy."""

import httpx
import pytest
import viser
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from server.app import create_app
from server.config import StudioConfig
from server.viser_access import TOKEN_HEADER

PROTOCOL = f"viser-v{viser.__version__}"
PROXY = "ws://127.0.0.1/viser"  # the scene socket on the studio's own port


@pytest.fixture(scope="module")
def loopback(tmp_path_factory):
    config = StudioConfig(
        data_dir=tmp_path_factory.mktemp("v"),
        viser=True,
        viser_port=0,
        rerun=False,
        seed_examples=False,
    )
    with TestClient(create_app(config), base_url="http://127.0.0.1") as c:
        yield c, c.app.state.studio


def test_viser_port_refuses_http_without_its_token(loopback):
    client, studio = loopback
    url = f"http://127.0.0.1:{studio.viser_server.get_port()}/"
    assert httpx.get(url, timeout=10).status_code == 403
    wrong = studio.viser_token[:-1] + ("A" if studio.viser_token[-1] != "A" else "B")
    assert httpx.get(url, headers={TOKEN_HEADER: wrong}, timeout=10).status_code == 403
    right = httpx.get(url, headers={TOKEN_HEADER: studio.viser_token}, timeout=10)
    assert right.status_code == 200 and "<html" in right.text.lower()


def test_viser_websocket_refuses_a_handshake_without_its_token(loopback):
    client, studio = loopback
    url = f"ws://127.0.0.1:{studio.viser_server.get_port()}"
    for headers in (None, {TOKEN_HEADER: "guess"}, {"Authorization": "Bearer guess"}):
        with pytest.raises(InvalidStatus) as refused:
            connect(url, subprotocols=[PROTOCOL], additional_headers=headers, open_timeout=10)
        assert refused.value.response.status_code == 403
    assert studio.viser_server.get_clients() == {}
    with connect(
        url,
        subprotocols=[PROTOCOL],
        additional_headers={TOKEN_HEADER: studio.viser_token},
        max_size=None,
    ) as ws:
        assert len(ws.recv(timeout=30)) > 0  # viser's first scene message


def test_the_page_gets_the_scene_through_the_proxy_and_never_the_token(loopback):
    client, studio = loopback
    studio_json = client.get("/api/studio")
    assert studio_json.json()["viser_url"] == "/viser/"
    assert studio.viser_token not in studio_json.text
    page = client.get("/viser/")
    assert page.status_code == 200 and "<html" in page.text.lower()
    assert studio.viser_token not in page.text
    with client.websocket_connect(PROXY, subprotocols=[PROTOCOL]) as ws:
        assert len(ws.receive_bytes()) > 0
    # a foreign page cannot ride the proxy either (the studio's Origin check)
    with pytest.raises(WebSocketDisconnect) as foreign:
        with client.websocket_connect(
            PROXY, subprotocols=[PROTOCOL], headers={"Origin": "http://evil.example"}
        ) as ws:
            ws.receive_bytes()
    assert foreign.value.code == 1008
    # a client's own copy of the header does not replace the studio's
    with client.websocket_connect(
        PROXY, subprotocols=[PROTOCOL], headers={TOKEN_HEADER: "guess"}
    ) as ws:
        assert len(ws.receive_bytes()) > 0
