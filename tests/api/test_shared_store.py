"""Several `affordkb serve` processes sharing one store (a real `oxigraph serve`, --store-url), each with its own
Prolog engine and mirror.

Which process answers a connection to `serve --workers 2` is the kernel's choice, so the properties are shown on
two single-worker servers on two ports against one store (deterministic: the write goes to one, the query to the
other), and once on `--workers 2` itself. A write acknowledged by any process is seen by a query at any process
that starts after the acknowledgement; writes to one scene stay serialised across processes (no lost update, and
each is validated against the scene as the one before it left it); a refused write leaves the store as it was;
kill -9 of a service process or of the store server loses no acknowledged write.
"""

from __future__ import annotations

import threading
import time

import httpx
import psutil
import pytest
from api_server import KITCHEN, Server, assert_documented, assert_problem
from store_server import OxigraphServer

from affordkb.kb.namespace import SCENE_BASE
from affordkb.kb.remote_store import STORE_NS

pytestmark = pytest.mark.slow

TOKEN = "shared"
AKB = "https://w3id.org/affordkb#"
STEP = "http://example.org/shared#step"
NT = {"Content-Type": "application/n-triples"}


def shared_servers(store: OxigraphServer, n: int = 2, *args: str) -> list[Server]:
    return [Server(None, TOKEN, "--store-url", store.url, *args).start() for _ in range(n)]


def stop_all(*things) -> None:
    for t in things:
        t.stop()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    s = OxigraphServer(tmp_path_factory.mktemp("shared") / "store").start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def pair(store):
    servers = shared_servers(store)
    yield servers
    stop_all(*servers)


def step(scene: str, who: str, i: int) -> str:
    return f"<urn:akb-test:{scene}/{who}/{i}> <{STEP}> \"{i}\" .\n"


def patch(c: httpx.Client, scene: str, add: str = "", remove: str = "") -> httpx.Response:
    return c.patch(f"/scenes/{scene}", json={"add": add, "remove": remove, "format": "nt"})


def mirror_count(c: httpx.Client, scene: str, predicate: str = STEP) -> int:
    """How many triples of the predicate the answering process's Prolog mirror holds for the scene."""
    r = c.post(f"/scenes/{scene}/query", json={"goal": f"aggregate_all(count, triple(_, '{predicate}', _), N)"})
    assert r.status_code == 200, r.text
    return r.json()["answers"][0]["N"]


def store_triples(c: httpx.Client, scene: str) -> set[str]:
    r = c.get(f"/scenes/{scene}", headers={"Accept": "application/n-triples"})
    assert r.status_code == 200, r.text
    return {line.strip() for line in r.text.splitlines() if line.strip()}


def version(store: OxigraphServer, scene: str) -> int | None:
    rows = store.select(f"SELECT ?v WHERE {{ GRAPH <{STORE_NS}versions> {{ <{SCENE_BASE}{scene}> <{STORE_NS}version> "
                        "?v } }")
    assert len(rows) <= 1, rows
    return int(rows[0]["v"]["value"]) if rows else None


def create_empty(c: httpx.Client, scene: str) -> None:
    r = c.post("/scenes", params={"id": scene}, content="", headers=NT)
    assert r.status_code == 201, r.text


# ---------------------------------------------------------------------- two servers, one store
def test_a_write_through_one_server_is_seen_by_a_query_through_the_other(pair):
    a, b = pair
    with a.client() as ca, b.client() as cb:
        r = ca.post("/scenes", params={"id": "kitchen"}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
        assert r.status_code == 201, r.text
        got = cb.post("/scenes/kitchen/query", json={"goal": "grasp_part(pouring, mug0, P)"}).json()
        assert got["answers"] == [{"P": {"iri": AKB + "mug0_handle"}}]
        assert "kitchen" in [s["id"] for s in cb.get("/scenes").json()]
        assert cb.get("/health").json()["shared"] is True
        for i in range(12):  # each write through one, the query through the other, at once after the answer
            writer, reader = (ca, cb) if i % 2 else (cb, ca)
            assert patch(writer, "kitchen", add=step("kitchen", "w", i)).status_code == 200
            assert mirror_count(reader, "kitchen") == i + 1
            assert step("kitchen", "w", i).strip() in store_triples(reader, "kitchen")
        assert patch(ca, "kitchen", remove=step("kitchen", "w", 0)).status_code == 200
        assert mirror_count(cb, "kitchen") == 11
        assert cb.delete("/scenes/kitchen").status_code == 204
        assert_problem(ca.post("/scenes/kitchen/query", json={"goal": "true"}), 404, "scene-not-found")
        assert_problem(patch(ca, "kitchen", add=step("kitchen", "w", 99)), 404, "scene-not-found")
        assert "kitchen" not in [s["id"] for s in ca.get("/scenes").json()]
        r = ca.post("/scenes", params={"id": "kitchen"}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
        assert r.status_code == 201  # made again: a mirror that held the old one sees the new one
        assert mirror_count(cb, "kitchen") == 0
        assert_problem(cb.post("/scenes", params={"id": "kitchen"}, content=KITCHEN,
                               headers={"Content-Type": "text/turtle"}), 409, "scene-exists")


def test_a_refused_write_leaves_the_shared_store_as_it_was(pair, store):
    a, b = pair
    with a.client() as ca, b.client() as cb:
        r = ca.post("/scenes", params={"id": "refused"}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
        assert r.status_code == 201
        before, v = store_triples(ca, "refused"), version(store, "refused")
        second_mass = f"<{AKB}mug0> <{AKB}mass> \"0.5\"^^<http://www.w3.org/2001/XMLSchema#double> .\n"
        assert_problem(patch(cb, "refused", add=step("refused", "x", 1) + second_mass), 422, "invalid-triples")
        assert version(store, "refused") == v
        assert store_triples(ca, "refused") == before == store_triples(cb, "refused")
        assert mirror_count(ca, "refused") == 0 == mirror_count(cb, "refused")
        # Geometry lives in one process: a shared store takes RDF scenes only, and says so.
        assert_problem(ca.post("/scenes", json={"builtin": "clutter", "seed": 0}), 501, "not-shared")
        frame = ca.post("/scenes/cam/frames", content=b"x", headers={"Content-Type": "application/octet-stream"})
        assert_problem(frame, 501, "not-shared")
        assert_documented(ca, "POST", "/scenes", 501)
        assert_documented(ca, "POST", "/scenes/{scene}/frames", 501)


def test_writes_to_one_scene_from_two_servers_lose_nothing(pair, store):
    """Two clients, one per server, add distinct triples to one scene as fast as they can: every acknowledged
    one is there at the end, and the store's version counts every commit once (no two shared a base)."""
    a, b = pair
    with a.client() as ca:
        create_empty(ca, "counter")
    acked: dict[str, list[int]] = {"a": [], "b": []}
    other: list[str] = []
    gate = threading.Barrier(2)

    def run(server: Server, who: str) -> None:
        with server.client() as c:
            gate.wait()
            for i in range(30):
                r = patch(c, "counter", add=step("counter", who, i))
                if r.status_code == 200:
                    acked[who].append(i)
                else:
                    other.append(f"{r.status_code} {r.text[:200]}")

    threads = [threading.Thread(target=run, args=(s, w)) for s, w in ((a, "a"), (b, "b"))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not other, other  # the write locks serialise them: no conflict reaches a client
    want = {step("counter", w, i).strip() for w, ids in acked.items() for i in ids}
    with a.client() as ca, b.client() as cb:
        assert store_triples(ca, "counter") == want == store_triples(cb, "counter")
        assert mirror_count(ca, "counter") == len(want) == mirror_count(cb, "counter") == 60
    assert version(store, "counter") == 1 + 60


def test_each_write_is_validated_against_the_one_before_it_whichever_server_took_it(pair, store):
    """Each round, both servers are asked at once to give one new object its mass: either alone is valid, both
    together break the shape (one mass at most), so one must be refused, seeing the other's."""
    a, b = pair
    with a.client() as ca:
        create_empty(ca, "masses")
    def run(k: int, i: int, server: Server, mass: str, gate: threading.Barrier, results: list[int]) -> None:
        with server.client() as c:
            gate.wait()
            body = (f"<{AKB}obj{k}> <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> <{AKB}Mug> .\n"
                    f"<{AKB}obj{k}> <{AKB}mass> \"{mass}\"^^<http://www.w3.org/2001/XMLSchema#double> .\n")
            results[i] = patch(c, "masses", add=body).status_code

    statuses = []
    for k in range(8):
        results, gate = [0, 0], threading.Barrier(2)
        threads = [threading.Thread(target=run, args=(k, i, server, mass, gate, results))
                   for i, (server, mass) in enumerate(((a, "0.1"), (b, "0.2")))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        statuses.append(sorted(results))
    assert statuses == [[200, 422]] * 8
    with b.client() as cb:
        assert mirror_count(cb, "masses", AKB + "mass") == 8
        assert len([t for t in store_triples(cb, "masses") if f"<{AKB}mass>" in t]) == 8


# ---------------------------------------------------------------------- kill -9
def test_kill9_of_a_server_loses_no_acknowledged_scene(tmp_path):
    store = OxigraphServer(tmp_path / "store").start()
    a, b = shared_servers(store)
    try:
        with a.client() as ca:
            for i in range(5):
                create_empty(ca, f"k{i}")
                for j in range(3):
                    assert patch(ca, f"k{i}", add=step(f"k{i}", "a", j)).status_code == 200
        a.kill9()
        with b.client() as cb:
            assert [s["id"] for s in cb.get("/scenes").json()] == [f"k{i}" for i in range(5)]
            assert all(mirror_count(cb, f"k{i}") == 3 for i in range(5))
        a = Server(None, TOKEN, "--store-url", store.url).start()  # a new process, an empty mirror
        with a.client() as ca:
            assert all(mirror_count(ca, f"k{i}") == 3 for i in range(5))
    finally:
        stop_all(a, b, store)


def test_kill9_of_the_store_loses_no_acknowledged_write(tmp_path):
    """Writes stream in through one server while the store server is killed (kill -9) and started again on its
    folder: every acknowledged write is there after, through both servers; a write the client did not hear
    acknowledged may be there or not, nothing else is; while the store is down, requests get 503 and Retry-After."""
    store = OxigraphServer(tmp_path / "store").start()
    a, b = shared_servers(store)
    acked: list[int] = []
    unsure: list[int] = []  # answered 503, or no answer: the write may have landed
    refused: list[str] = []
    stop = threading.Event()
    try:
        with a.client() as ca:
            create_empty(ca, "stream")

        def write() -> None:
            with a.client(timeout=60) as c:
                i = 0
                while not stop.is_set():
                    try:
                        r = patch(c, "stream", add=step("stream", "a", i))
                    except httpx.TransportError:
                        unsure.append(i)
                    else:
                        if r.status_code == 200:
                            acked.append(i)
                        elif r.status_code == 503 and r.headers.get("retry-after"):
                            unsure.append(i)
                            time.sleep(0.05)
                        else:
                            refused.append(f"{r.status_code} {r.text[:200]}")
                    i += 1

        writer = threading.Thread(target=write)
        writer.start()
        _wait(lambda: len(acked) >= 30, "30 acknowledged writes")
        store.kill9()
        _wait(lambda: unsure, "a write answered 503 while the store is down")
        with b.client() as cb:
            assert_problem(cb.get("/scenes"), 503, "store-unavailable")
            assert_documented(cb, "GET", "/scenes", 503)  # the document is the app's, the store not needed
        store.start()  # the same folder and port
        n = len(acked)
        _wait(lambda: len(acked) >= n + 30, "30 more acknowledged writes after the restart")
        stop.set()
        writer.join(timeout=60)
        assert not refused, refused
        with a.client() as ca, b.client() as cb:
            held = store_triples(cb, "stream")
            assert held == store_triples(ca, "stream")
            want = {step("stream", "a", i).strip() for i in acked}
            maybe = {step("stream", "a", i).strip() for i in unsure}
            assert want <= held <= want | maybe
            assert mirror_count(ca, "stream") == len(held) == mirror_count(cb, "stream")
    finally:
        stop.set()
        stop_all(a, b, store)


def _wait(done, what: str, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


# ---------------------------------------------------------------------- serve --workers 2
def _workers(server: Server) -> list[psutil.Process]:
    """The worker processes uvicorn started (multiprocessing's spawn), not its resource tracker."""
    out = []
    for p in psutil.Process(server.proc.pid).children(recursive=True):
        try:  # a killed worker stays a zombie until uvicorn reaps it
            if p.status() != psutil.STATUS_ZOMBIE and "spawn_main" in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


def _settled(server: Server, n: int) -> list[psutil.Process]:
    """Wait until n workers are up and idle (each has loaded Prolog and the knowledge graphs)."""
    def idle() -> bool:
        procs = _workers(server)
        if len(procs) != n:
            return False
        try:
            t0 = [p.cpu_times().user for p in procs]
            time.sleep(0.5)
            return all(p.cpu_times().user - t < 0.05 for p, t in zip(procs, t0))
        except psutil.Error:  # one went meanwhile
            return False

    _wait(idle, f"{n} idle workers", 180)
    return _workers(server)


def _fresh(server: Server, method: str, path: str, **kw) -> httpx.Response:
    """One request on a connection of its own (so the kernel may give it to either worker); a connection a
    killed worker drops is tried again."""
    for _ in range(20):
        try:
            with server.client() as c:
                return c.request(method, path, **kw)
        except httpx.TransportError:
            time.sleep(0.2)
    raise AssertionError(f"{method} {path}: no worker answered")


def test_serve_with_two_workers(tmp_path):
    store = OxigraphServer(tmp_path / "store").start()
    server = Server(None, TOKEN, "--store-url", store.url, "--workers", "2").start()
    try:
        workers = _settled(server, 2)
        cpu0 = [p.cpu_times() for p in workers]
        r = _fresh(server, "POST", "/scenes", params={"id": "w"}, content=KITCHEN,
                   headers={"Content-Type": "text/turtle"})
        assert r.status_code == 201, r.text
        count = {"goal": f"aggregate_all(count, triple(_, '{STEP}', _), N)"}
        for i in range(20):
            r = _fresh(server, "PATCH", "/scenes/w", json={"add": step("w", "x", i), "format": "nt"})
            assert r.status_code == 200, r.text
            assert _fresh(server, "POST", "/scenes/w/query", json=count).json()["answers"][0]["N"] == i + 1
        busy = [sum(p.cpu_times()[:2]) - sum(c[:2]) for p, c in zip(workers, cpu0)]
        assert all(b > 0.05 for b in busy), f"CPU seconds per worker while serving: {busy}"  # both answered
        workers[0].kill()  # SIGKILL: uvicorn starts another; the other worker answers meanwhile
        for i in range(20, 30):
            r = _fresh(server, "PATCH", "/scenes/w", json={"add": step("w", "x", i), "format": "nt"})
            assert r.status_code == 200, r.text
        assert _fresh(server, "POST", "/scenes/w/query", json=count).json()["answers"][0]["N"] == 30
        _settled(server, 2)
        assert version(store, "w") == 1 + 30
    finally:
        stop_all(server, store)
