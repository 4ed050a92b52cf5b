"""What a web page on another origin can make a browser send: the README's threat model says it cannot write.

A browser sends a cross-origin POST without asking first (no preflight) only with a "simple" content type
(text/plain, form data). The service must not act on such a body, and must grant no preflight.
"""

from api_server import KITCHEN, Server

PAGE = "http://evil.example"


def test_simple_cross_origin_writes_do_nothing(tmp_path):
    s = Server(tmp_path / "store").start()  # no token: the case where only the browser's rules protect
    try:
        with s.client() as c:
            assert c.post("/scenes", params={"id": "k"}, content=KITCHEN,
                          headers={"Content-Type": "text/turtle"}).status_code == 201
            before = c.get("/scenes/k", headers={"Accept": "application/n-triples"}).text
            simple = {"Origin": PAGE, "Content-Type": "text/plain"}
            r = c.post("/scenes/k/query", content='{"goal": "object(X)"}', headers=simple)
            assert r.status_code in (415, 422), r.text  # not read as JSON, so no goal runs
            r = c.post("/scenes", params={"id": "evil"}, content=KITCHEN, headers=simple)
            assert r.status_code == 415, r.text
            r = c.post("/scenes", params={"id": "evil"}, content="a=b",
                       headers={"Origin": PAGE, "Content-Type": "application/x-www-form-urlencoded"})
            assert r.status_code == 415, r.text
            # A preflight for a JSON or Turtle body is not granted: no CORS headers at all.
            r = c.options("/scenes/k", headers={"Origin": PAGE, "Access-Control-Request-Method": "PATCH",
                                                 "Access-Control-Request-Headers": "content-type"})
            assert "access-control-allow-origin" not in {k.lower() for k in r.headers}
            assert [x["id"] for x in c.get("/scenes").json()] == ["k"]
            assert c.get("/scenes/k", headers={"Accept": "application/n-triples"}).text == before
    finally:
        s.stop()
