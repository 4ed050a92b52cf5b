"""With --store DIR, a server killed with SIGKILL comes back with every scene it acknowledged."""

from api_server import AKB, KITCHEN, Server

TOKEN = "persist"


def test_kill9_and_restart_keeps_scenes(tmp_path):
    store = tmp_path / "store"
    first = Server(store, TOKEN).start()
    try:
        with first.client() as c:
            assert c.post("/scenes", params={"id": "kitchen"}, content=KITCHEN,
                          headers={"Content-Type": "text/turtle"}).status_code == 201
            assert c.post("/scenes", params={"id": "tiny"},
                          json={"objects": [{"name": "mug3", "category": "Mug"}]}).status_code == 201
            prefix = f"@prefix akb: <{AKB}> .\n"
            r = c.patch("/scenes/kitchen", json={"remove": prefix + "akb:risk_bottle0_cup1 akb:riskScore 0.85e0 .",
                                                 "add": prefix + "akb:risk_bottle0_cup1 akb:riskScore 0.3e0 ."})
            assert r.status_code == 200
            assert c.post("/scenes", params={"id": "gone"}, content=KITCHEN,
                          headers={"Content-Type": "text/turtle"}).status_code == 201
            assert c.delete("/scenes/gone").status_code == 204
            before = {sid: c.get(f"/scenes/{sid}", headers={"Accept": "application/n-triples"}).text
                      for sid in ("kitchen", "tiny")}
    finally:
        first.kill9()  # no shutdown handler runs: only what was durable when acknowledged survives
    second = Server(store, TOKEN).start()
    try:
        with second.client() as c:
            assert sorted(s["id"] for s in c.get("/scenes").json()) == ["kitchen", "tiny"]
            for sid, text in before.items():
                after = c.get(f"/scenes/{sid}", headers={"Accept": "application/n-triples"}).text
                assert sorted(after.splitlines()) == sorted(text.splitlines())
            # ... and Prolog has them too: the rules answer over the restored, patched scene.
            assert c.get("/scenes/kitchen/replan").json()["replan"] is False
            q = c.post("/scenes/tiny/query", json={"goal": "object(mug3)"}).json()
            assert q["count"] == 1
    finally:
        second.stop()
