import itertools

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")

from api_server import KITCHEN, TOKEN, Server  # noqa: E402

_ids = itertools.count()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """One server for the tests of this folder: on-disk store, bearer token required."""
    s = Server(tmp_path_factory.mktemp("store"), TOKEN).start()
    yield s
    s.stop()


@pytest.fixture
def client(server):
    with server.client() as c:
        yield c


@pytest.fixture
def kitchen(client, request):
    """A fresh copy of examples/kitchen.ttl as a scene of its own; its id."""
    sid = f"k{next(_ids)}-{request.node.name[:30]}".replace("[", "-").replace("]", "")
    sid = "".join(ch if ch.isalnum() or ch in "._-" else "-" for ch in sid)
    r = client.post("/scenes", params={"id": sid}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
    assert r.status_code == 201, r.text
    return sid
