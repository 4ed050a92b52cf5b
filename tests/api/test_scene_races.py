"""Writes to one scene at the same moment from real concurrent clients: no ghost scenes.

A PATCH racing a DELETE lands before it or answers 404; it never brings the scene back. Whatever the
order, GET /scenes lists exactly the scenes GET /scenes/{id} answers for, and a kill -9 and restart
keeps both (and every scene's triples) as they were.
"""

from __future__ import annotations

import threading

import httpx
from api_server import Server

TOKEN = "races"
TRIES = 40
EX = "http://example.org/races#"
NT = {"Content-Type": "application/n-triples"}


def body(scene: str, what: str, n: int) -> str:
    # Enough triples that parsing the PATCH takes a while: the window between its check and its commit.
    return "".join(f"<urn:akb-test:{scene}/{what}/{i}> <{EX}{what}> \"{i}\" .\n" for i in range(n))


def at_once(*calls) -> list[httpx.Response]:
    """Run the calls in threads released together; their responses in order."""
    gate = threading.Barrier(len(calls))
    out: list[httpx.Response | None] = [None] * len(calls)

    def run(i: int) -> None:
        gate.wait()
        out[i] = calls[i]()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(calls))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert all(r is not None for r in out)
    return out  # type: ignore[return-value]


def snapshot(server: Server) -> dict[str, str]:
    """Scene id -> sorted N-Triples, for every listed scene; asserts each listed scene answers GET."""
    with server.client() as c:
        listed = [s["id"] for s in c.get("/scenes").json()]
        out = {}
        for sid in listed:
            r = c.get(f"/scenes/{sid}", headers={"Accept": "application/n-triples"})
            assert r.status_code == 200, f"{sid} is listed but GET answers {r.status_code}"
            out[sid] = "\n".join(sorted(r.text.splitlines()))
        return out


def test_patch_delete_post_races_leave_no_ghosts(tmp_path):
    server = Server(tmp_path / "store", TOKEN).start()
    try:
        clients = [server.client() for _ in range(3)]
        patch, delete, post = clients
        expect: dict[str, set[str]] = {}  # scene -> what it holds, by the order the answers imply
        for i in range(TRIES):
            sid = f"race{i}"
            assert post.post("/scenes", params={"id": sid}, content=body(sid, "made", 3), headers=NT).status_code == 201
            p, d = at_once(lambda s=sid: patch.patch(f"/scenes/{s}", json={"add": body(s, "patched", 300),
                                                                            "format": "nt"}),
                           lambda s=sid: delete.delete(f"/scenes/{s}"))
            assert d.status_code == 204, d.text
            assert p.status_code in (200, 404), p.text
            assert delete.get(f"/scenes/{sid}").status_code == 404
            if i % 2:  # and again: a PATCH, a DELETE (404 now) and a POST that makes it anew, all at once
                p, d, n = at_once(lambda s=sid: patch.patch(f"/scenes/{s}", json={"add": body(s, "patched", 300),
                                                                                  "format": "nt"}),
                                  lambda s=sid: delete.delete(f"/scenes/{s}"),
                                  lambda s=sid: post.post("/scenes", params={"id": s}, content=body(s, "made", 3),
                                                          headers=NT))
                assert n.status_code == 201 and p.status_code in (200, 404) and d.status_code in (204, 404)
                if d.status_code == 404:  # the DELETE came first, so the scene is the POST's, PATCHed or not
                    expect[sid] = {"made"} | ({"patched"} if p.status_code == 200 else set())
        before = snapshot(server)
        for sid, parts in expect.items():
            assert sid in before
            assert {line.split()[1].rsplit("#", 1)[1].rstrip(">") for line in before[sid].splitlines()} == parts, sid
        assert set(before) == set(expect)
        for c in clients:
            c.close()
    finally:
        server.kill9()
    server = Server(tmp_path / "store", TOKEN).start()
    try:
        assert snapshot(server) == before
    finally:
        server.stop()
