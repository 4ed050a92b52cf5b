"""kill -9 while writes stream in: after the restart every scene is as its last acknowledged write left it,
or as the one write then in flight would leave it; never anything in between, nothing acknowledged lost.

Each write moves its scene to a new generation: the scene's akb-test gen triple and label name it, and every
item triple it adds is tagged with it, so a half-applied write shows as a state the client never asked for.
Both sides are checked: GET /scenes/{id} (Oxigraph through rdflib) and a sandboxed query (the Prolog mirror).
AFFORDKB_KILL_ROUNDS and AFFORDKB_KILL_SEED run it longer or differently (e.g. 30 rounds by hand).
"""

from __future__ import annotations

import json
import os
import random
import threading
import time
from dataclasses import dataclass, field

import httpx
import pytest
from api_server import Server
from rdflib import Graph, Literal, URIRef

from affordkb.kb.terms import Triple, ntriples

ROUNDS = int(os.environ.get("AFFORDKB_KILL_ROUNDS", "8"))
SEED = int(os.environ.get("AFFORDKB_KILL_SEED", "11"))
WRITERS, SCENES_PER_WRITER = 4, 2
POST_SIZES, PATCH_SIZES = (0, 1, 100, 1000), (1, 1, 100, 100, 1000, 1200)
TOKEN = "durable"
EX = "http://example.org/durability#"
GEN, TAG, LABEL = URIRef(EX + "gen"), URIRef(EX + "tag"), URIRef(EX + "label")
NT = {"Content-Type": "application/n-triples"}


def gen_iri(g: int) -> URIRef:
    return URIRef(f"urn:akb-test:gen/{g}")


def label(g: int) -> Literal:
    # Escapes, a language tag and non-ASCII text cross the SPARQL update and the mirror as they are.
    return Literal(f'génération {g}: "quoted"\n\ttab \\u0041 back\\slash', lang="fr")


@dataclass(frozen=True)
class Content:
    """A scene's state in the test's own terms: its generation (None: an empty scene) and item -> generation."""

    gen: int | None = None
    items: tuple[tuple[str, int], ...] = ()

    def triples(self, scene: str) -> set[Triple]:
        out: set[Triple] = {(URIRef(i), TAG, gen_iri(g)) for i, g in self.items}
        if self.gen is not None:
            subject = URIRef(f"urn:akb-test:{scene}")
            out |= {(subject, GEN, gen_iri(self.gen)), (subject, LABEL, label(self.gen))}
        return out


State = Content | None  # None: no such scene
NOTHING = object()  # no write in flight


class Refused(Exception):
    """The server answered a write with an unexpected status (recorded in the tally; the test fails)."""


@dataclass
class Known:
    """What the client knows of one scene: the state of its last acknowledged write, and of the write in flight."""

    acked: State = None
    inflight: object = NOTHING
    next_item: int = 0


@dataclass
class Tally:
    acked: int = 0
    inflight_landed: int = 0
    inflight_lost: int = 0
    errors: list[str] = field(default_factory=list)


class Writer(threading.Thread):
    """One client streaming writes to the scenes it alone writes, until the server dies under it."""

    def __init__(self, server: Server, scenes: dict[str, Known], counter, rng: random.Random, tally: Tally) -> None:
        super().__init__(daemon=True)
        self.server, self.scenes, self.counter, self.rng, self.tally = server, scenes, counter, rng, tally

    def run(self) -> None:
        with self.server.client(timeout=60) as c:
            while True:
                scene = self.rng.choice(sorted(self.scenes))
                known = self.scenes[scene]
                try:
                    if known.acked is None:
                        self._post(c, scene, known)
                    elif self.rng.random() < 0.12:
                        self._write(known, None, lambda path=f"/scenes/{scene}": c.delete(path), 204)
                    else:
                        self._patch(c, scene, known)
                except httpx.TransportError:
                    return  # killed: the write in flight stays in flight
                except Refused:
                    return

    def _write(self, known: Known, after: State, send, status: int) -> None:
        known.inflight = after  # before sending: from here on the server may have applied it
        r = send()
        if r.status_code != status:
            self.tally.errors.append(f"{r.request.method} {r.request.url.path}: {r.status_code} {r.text[:300]}")
            raise Refused
        known.acked, known.inflight = after, NOTHING
        self.tally.acked += 1

    def _items(self, scene: str, known: Known, n: int, g: int) -> tuple[tuple[str, int], ...]:
        first, known.next_item = known.next_item, known.next_item + n
        return tuple((f"urn:akb-test:{scene}/item/{i}", g) for i in range(first, first + n))

    def _post(self, c: httpx.Client, scene: str, known: Known) -> None:
        n = self.rng.choice(POST_SIZES)
        g = next(self.counter)
        after = Content(g, self._items(scene, known, n, g)) if n else Content()
        body = ntriples(sorted(after.triples(scene)))
        self._write(known, after, lambda: c.post("/scenes", params={"id": scene}, content=body, headers=NT), 201)

    def _patch(self, c: httpx.Client, scene: str, known: Known) -> None:
        before = known.acked
        assert before is not None
        n = self.rng.choice(PATCH_SIZES)
        g = next(self.counter)
        gone = dict(before.items[:n])  # the oldest items go, n new ones come
        after = Content(g, tuple(x for x in before.items if x[0] not in gone) + self._items(scene, known, n, g))
        old, new = before.triples(scene), after.triples(scene)
        body = {"remove": ntriples(sorted(old - new)), "add": ntriples(sorted(new - old)), "format": "nt"}
        self._write(known, after, lambda: c.patch(f"/scenes/{scene}", json=body), 200)


def stored(c: httpx.Client, scene: str) -> set[Triple] | None:
    r = c.get(f"/scenes/{scene}", headers={"Accept": "application/n-triples"})
    if r.status_code == 404:
        return None
    assert r.status_code == 200, r.text
    return set(Graph().parse(data=r.text, format="nt"))


def mirrored(c: httpx.Client, scene: str) -> tuple[list, list, list]:
    """The scene as Prolog holds it: its generations, labels and the sorted item tags."""
    goal = (f"findall(G, triple(_, '{GEN}', G), Gs), findall(L, triple(_, '{LABEL}', L), Ls), "
            f"findall(T, triple(_, '{TAG}', T), Ts0), msort(Ts0, Ts)")
    r = c.post(f"/scenes/{scene}/query", json={"goal": goal, "timeout_ms": 10000})
    assert r.status_code == 200, r.text
    a = r.json()["answers"][0]
    return ([g["iri"] for g in a["Gs"]], [(x["literal"], x["lang"]) for x in a["Ls"]], [t["iri"] for t in a["Ts"]])


def expected_mirror(content: Content) -> tuple[list, list, list]:
    if content.gen is None:
        gens, labels = [], []
    else:
        lit = label(content.gen)
        gens, labels = [str(gen_iri(content.gen))], [(str(lit), lit.language)]
    return gens, labels, sorted(str(gen_iri(g)) for _, g in content.items)


def check(server: Server, scenes: dict[str, Known], tally: Tally, where: str) -> None:
    """Every scene holds its acknowledged state or its in-flight one, on both sides; afterwards that is acked."""
    with server.client() as c:
        listed = {s["id"] for s in c.get("/scenes").json()}
        for scene, known in sorted(scenes.items()):
            actual = stored(c, scene)
            candidates = [known.acked] + ([known.inflight] if known.inflight is not NOTHING else [])
            matches = [s for s in candidates if (None if s is None else s.triples(scene)) == actual]
            assert matches, (f"{where}: scene {scene} holds {len(actual or ())} triples, neither its acknowledged "
                             f"state nor its in-flight one (gens {[getattr(s, 'gen', None) for s in candidates]})")
            now = matches[0]
            assert (scene in listed) == (now is not None), f"{where}: {scene} listed={scene in listed}, state={now}"
            if now is not None:
                assert mirrored(c, scene) == expected_mirror(now), f"{where}: Prolog's {scene} differs from the store"
            if known.inflight is not NOTHING:
                if now is known.inflight and known.inflight is not known.acked:
                    tally.inflight_landed += 1
                else:
                    tally.inflight_lost += 1
            known.acked, known.inflight = now, NOTHING


@pytest.mark.slow
def test_kill9_mid_write_keeps_acknowledged_and_whole_writes(tmp_path):
    rng = random.Random(SEED)
    counter = iter(range(1, 10**9))
    scenes = {f"w{w}s{j}": Known() for w in range(WRITERS) for j in range(SCENES_PER_WRITER)}
    tally = Tally()
    server = Server(tmp_path / "store", TOKEN).start()
    try:
        for round_ in range(ROUNDS):
            where = f"round {round_} (AFFORDKB_KILL_SEED={SEED})"
            writers = [Writer(server, {s: k for s, k in scenes.items() if s.startswith(f"w{w}s")}, counter,
                              random.Random(rng.random()), tally) for w in range(WRITERS)]
            for w in writers:
                w.start()
            time.sleep(rng.uniform(0.3, 2.0))
            server.kill9()
            server.stop()  # closes its log
            for w in writers:
                w.join(timeout=60)
            assert not tally.errors, f"{where}: {tally.errors[:3]}"
            server = Server(tmp_path / "store", TOKEN).start()
            check(server, scenes, tally, where)
    finally:
        server.stop()
    print(f"\n{ROUNDS} kill rounds, seed {SEED}: {tally.acked} acknowledged writes, in flight at the kill: "
          f"{tally.inflight_landed} landed whole, {tally.inflight_lost} not at all")
    assert tally.acked > 0  # the writes did stream


def test_restart_drops_half_built_and_forgets_stale_simulated_scenes(tmp_path):
    """A built-in scene the server died building (still pending on disk) goes whole on restart; an entry whose
    scene is gone (killed between the drop and the forgetting) is forgotten before a new scene takes its id."""
    from affordkb.api.service import SIMS_FILE
    from affordkb.kb.store import Store

    directory = tmp_path / "store"
    store = Store(directory, engine=None, validate=False)
    for scene in ("half", "whole", "rdf"):
        store.add(scene, Content(1).triples(scene))
    store.close()
    sims = directory / SIMS_FILE
    sims.write_text(json.dumps({"half": {"builtin": "clutter", "seed": 0, "pending": True},
                                "whole": {"builtin": "clutter", "seed": 1}, "gone": {"builtin": "clutter", "seed": 2}}))
    server = Server(directory, TOKEN).start()
    try:
        with server.client() as c:
            assert {x["id"]: x["plannable"] for x in c.get("/scenes").json()} == {"rdf": False, "whole": True}
            assert c.get("/scenes/half").status_code == 404
            made = c.post("/scenes", params={"id": "gone"}, content=ntriples(Content(2).triples("gone")), headers=NT)
            assert made.status_code == 201, made.text
    finally:
        server.kill9()
    assert json.loads(sims.read_text()) == {"whole": {"builtin": "clutter", "seed": 1}}
    server = Server(directory, TOKEN).start()
    try:
        with server.client() as c:
            listed = {x["id"]: x["plannable"] for x in c.get("/scenes").json()}
            assert listed == {"gone": False, "rdf": False, "whole": True}  # "gone" is an RDF scene, not clutter
    finally:
        server.stop()
