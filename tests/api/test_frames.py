"""Camera frames over HTTP, the real robot's path: POST /scenes/{id}/frames with an RGB-D .npz, then /plan on what
it shows, with no simulator behind the scene; a restarted server still plans; hostile frames are refused naming
the array at fault and leave the store (and the frame on file) as they were. Against a real `affordkb serve`.

The frames are rendered once from the built-in clutter scene and saved as a camera would write them
(RGBDFrame.save); the server gets the file's bytes. 384 x 384 pixels: at 256 the mug's handle covers about 60
pixels of the exact segmentation, too few for a handle grasp to pass the perceived planner's path checks.
"""

from __future__ import annotations

import dataclasses
import io
import os
import zipfile

import numpy as np
import pytest
from api_server import KITCHEN, Server, assert_problem

from affordkb.api.frame_files import FrameFiles
from affordkb.kb.store import Store

NPZ = {"Content-Type": "application/octet-stream"}
SIZE = 384


@dataclasses.dataclass(frozen=True)
class Frames:
    first: bytes  # clutter, seed 0, from agentview
    second: bytes  # the same view with the knife gone (no segment, no depth where it lay)
    arrays: dict[str, np.ndarray]  # the first frame's arrays, to make hostile variants of


@pytest.fixture(scope="module")
def frames(tmp_path_factory) -> Frames:
    pytest.importorskip("robosuite")  # to render the frames (the server's plans use no simulator)
    pytest.importorskip("fcl")
    from affordkb.perception.frame import RGBDFrame
    from affordkb.pipeline import Pipeline

    d = tmp_path_factory.mktemp("frames")
    p = Pipeline("clutter", encoder="lexical", perception="perceived", size=SIZE)
    try:
        p.reset()
        p.perceive()
        p.frame.save(d / "first.npz")
    finally:
        p.env.close()
    f = RGBDFrame.load(d / "first.npz")
    knife = next(k for k, v in f.instance_names.items() if v == "knife0")
    gone = f.instance_ids == knife
    parts = {k: v for k, v in f.part_names.items() if v[0] != "knife0"}
    second = dataclasses.replace(
        f, depth=np.where(gone, 0, f.depth).astype(f.depth.dtype), instance_ids=np.where(gone, 0, f.instance_ids),
        part_ids=np.where(np.isin(f.part_ids, list(parts)), f.part_ids, 0),
        instance_names={k: v for k, v in f.instance_names.items() if v != "knife0"}, part_names=parts, time=1.0)
    second.save(d / "second.npz")
    with np.load(d / "first.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return Frames((d / "first.npz").read_bytes(), (d / "second.npz").read_bytes(), arrays)


def npz(**arrays) -> bytes:
    b = io.BytesIO()
    np.savez_compressed(b, **arrays)
    return b.getvalue()


def scene_text(client, sid: str) -> str:
    r = client.get(f"/scenes/{sid}", headers={"Accept": "application/n-triples"})
    assert r.status_code == 200, r.text
    return "".join(sorted(r.text.splitlines(keepends=True)))


def post_frame(client, sid: str, body: bytes, **headers):
    return client.post(f"/scenes/{sid}/frames", content=body, headers={**NPZ, **headers})


def plan_parts(client, sid: str) -> list[str]:
    """A plan for pouring (the knowledge: the handle; whether a handle grasp passes the checks on a perceived
    mug is the perceived-vs-oracle tables' question, not this path's) and one for pick-and-place, which must
    find a grasp on the mug."""
    r = client.post(f"/scenes/{sid}/plan", json={"task": "pouring", "object": "mug0"})
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["object"] == "mug0" and plan["grasp_parts"] == ["akb:mug0_handle"]
    assert {g["part"] for g in plan["ranked"]} <= {"handle"}, plan["ranked"]
    r = client.post(f"/scenes/{sid}/plan", json={"task": "pick_and_place", "object": "mug0"})
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["ranked"], plan["rejected"]
    assert plan["ranked"][0]["part"] in ("handle", "body")  # the best grasp is on the mug
    return [g["part"] for g in plan["ranked"]]


@pytest.fixture(scope="module")
def cam(server, frames) -> str:
    """A scene made from the first frame, on the session's server."""
    with server.client(timeout=300) as c:
        r = post_frame(c, "cam", frames.first)
        assert r.status_code == 201, r.text
    return "cam"


# ---------------------------------------------------------------------- the way that works
@pytest.mark.slow
def test_a_frame_creates_a_scene_that_plans_with_no_simulator(server, client, frames):
    r = post_frame(client, "cam-new", frames.first, **{"Content-Type": "application/x-npz"})
    assert r.status_code == 201, r.text
    assert r.headers["location"] == "/scenes/cam-new"
    out = r.json()
    objects = {o["name"]: o for o in out["objects"]}
    assert objects["mug0"]["category"] == "Mug" and "mug0_handle" in objects["mug0"]["parts"]
    assert out["created"] is True and out["table"] is True and out["plannable"] is True
    assert out["added"] > 0 and out["removed"] == 0 and out["triples"] == out["added"]
    assert ("cam-new", True) in [(x["id"], x["plannable"]) for x in client.get("/scenes").json()]
    assert "mug0_handle" in client.get("/scenes/cam-new").text
    assert (server.store / "affordkb-frames" / "cam-new" / "frame.npz").read_bytes() == frames.first
    plan_parts(client, "cam-new")
    body = assert_problem(client.post("/scenes/cam-new/plan", json={"task": "pouring", "object": "mug0",
                                                                    "perception": "oracle"}), 409, "no-oracle")
    assert body["part"] == "perception"
    body = assert_problem(client.post("/scenes/cam-new/plan", json={"task": "pouring"}), 422, "invalid-request")
    assert body["part"] == "object"
    assert client.delete("/scenes/cam-new").status_code == 204
    assert not (server.store / "affordkb-frames" / "cam-new").exists()
    assert_problem(client.post("/scenes/cam-new/plan", json={"task": "pouring", "object": "mug0"}),
                   404, "scene-not-found")


@pytest.mark.slow
def test_a_second_frame_updates_the_scene(client, frames):
    assert post_frame(client, "cam2", frames.first).status_code == 201
    r = post_frame(client, "cam2", frames.second)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["created"] is False and out["removed"] > 0
    assert "knife0" not in {o["name"] for o in out["objects"]} and "mug0" in {o["name"] for o in out["objects"]}
    assert "knife0" not in client.get("/scenes/cam2").text
    plan_parts(client, "cam2")
    assert client.delete("/scenes/cam2").status_code == 204


@pytest.mark.slow
def test_a_restarted_server_plans_on_the_saved_frame(tmp_path, frames):
    store = tmp_path / "store"
    first = Server(store, "frames").start()
    try:
        with first.client(timeout=300) as c:
            assert post_frame(c, "real", frames.first).status_code == 201
            assert post_frame(c, "real", frames.second).status_code == 200
            before = plan_parts(c, "real")
            triples = scene_text(c, "real")
    finally:
        first.kill9()  # no shutdown handler: only what was durable when acknowledged survives
    second = Server(store, "frames").start()
    try:
        with second.client(timeout=300) as c:
            assert [(x["id"], x["plannable"]) for x in c.get("/scenes").json()] == [("real", True)]
            assert scene_text(c, "real") == triples
            assert plan_parts(c, "real") == before  # the second frame, perceived again
            assert "knife0" not in c.get("/scenes/real").text
            assert c.delete("/scenes/real").status_code == 204
            assert not (store / "affordkb-frames" / "real").exists()
    finally:
        second.stop()


@pytest.mark.slow
def test_frames_need_the_token_and_an_npz_media_type(server, frames, cam):
    for token in (None, "wrong"):
        with server.client(token=token) as c:
            assert_problem(post_frame(c, cam, frames.first), 401, "unauthorized")
    with server.client() as c:
        body = assert_problem(post_frame(c, cam, frames.first, **{"Content-Type": "image/png"}),
                              415, "unsupported-media-type")
        assert body["part"] == "Content-Type"


@pytest.mark.slow
def test_a_simulated_scene_takes_no_frames(server, client, frames):
    with server.client(timeout=300) as c:  # a built-in scene is simulated on creation
        assert c.post("/scenes", params={"id": "sim-cam"}, json={"builtin": "mug", "seed": 0}).status_code == 201
    before = scene_text(client, "sim-cam")
    body = assert_problem(post_frame(client, "sim-cam", frames.first), 409, "simulated-scene")
    assert body["part"] == "scene"
    assert scene_text(client, "sim-cam") == before
    assert client.delete("/scenes/sim-cam").status_code == 204


# ---------------------------------------------------------------------- hostile frames
class Evil:
    """Unpickling this makes a directory: proof that the server unpickled something."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return os.makedirs, (self.path,)


def npz_bomb(arrays: dict[str, np.ndarray], name: str, shape: tuple[int, ...], descr: str) -> bytes:
    """An npz of a few kB whose `name` claims `shape`: its header says so, its data is a few zero bytes."""
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w", zipfile.ZIP_DEFLATED) as zf:
        for k, v in arrays.items():
            h = io.BytesIO()
            if k == name:
                np.lib.format.write_array_header_1_0(h, {"descr": descr, "fortran_order": False, "shape": shape})
                h.write(bytes(4096))
            else:
                np.lib.format.write_array(h, v)
            zf.writestr(f"{k}.npy", h.getvalue())
    return b.getvalue()


def hostile(a: dict[str, np.ndarray], marker: str) -> dict[str, tuple[bytes, int, str, str]]:
    """case -> (body, status, problem type, part)."""
    nan = a["depth"].copy()
    nan[5, 7] = np.nan
    names = np.array([*a["instance_names"], Evil(marker)], dtype=object)
    seg = ("instance_ids", "part_ids", "instance_names", "part_names")
    big = (1300, 1100)  # 1.43 million pixels, past 1280 x 1024; compressed zeros are a few kB
    return {
        "not-an-npz": (b"GIF89a" + bytes(64), 400, "frame-syntax", "body"),
        "truncated": (npz(**a)[:5000], 400, "frame-syntax", "body"),
        "pickled-object-array": (npz(**{**a, "instance_names": names}), 422, "invalid-frame", "instance_names"),
        "depth-in-millimetres": (npz(**{**a, "depth": (a["depth"] * 1000).astype(np.uint16)}), 422, "invalid-frame",
                                 "depth"),
        "depth-nan": (npz(**{**a, "depth": nan}), 422, "invalid-frame", "depth"),
        "depth-negative": (npz(**{**a, "depth": -a["depth"]}), 422, "invalid-frame", "depth"),
        "depth-3d": (npz(**{**a, "depth": a["depth"][..., None]}), 422, "invalid-frame", "depth"),
        "rgb-shape": (npz(**{**a, "rgb": a["rgb"][:, :100]}), 422, "invalid-frame", "rgb"),
        "rgb-dtype": (npz(**{**a, "rgb": a["rgb"].astype(np.float32)}), 422, "invalid-frame", "rgb"),
        "ids-shape": (npz(**{**a, "instance_ids": a["instance_ids"][:100]}), 422, "invalid-frame", "instance_ids"),
        "intrinsics-shape": (npz(**{**a, "intrinsics": np.eye(4)}), 422, "invalid-frame", "intrinsics"),
        "extrinsics-not-a-pose": (npz(**{**a, "extrinsics": a["extrinsics"] * 2}), 422, "invalid-frame",
                                  "extrinsics"),
        "missing-intrinsics": (npz(**{k: v for k, v in a.items() if k != "intrinsics"}), 422, "invalid-frame",
                               "intrinsics"),
        "unknown-array": (npz(**a, script=np.array("rm -rf /")), 422, "invalid-frame", "script.npy"),
        "name-not-a-local-name": (npz(**{**a, "instance_names": np.array(["1=mug0> <http://x.org/y"])}), 422,
                                  "invalid-frame", "instance_names"),
        "unnamed-instances": (npz(**{**a, "instance_names": np.array([], dtype="<U8")}), 422, "invalid-frame",
                              "instance_names"),
        "too-many-pixels": (npz(depth=np.zeros(big, np.float32), intrinsics=a["intrinsics"],
                                extrinsics=a["extrinsics"]), 413, "frame-too-large", "depth"),
        "npz-bomb-depth": (npz_bomb(a, "depth", (100_000, 100_000), "<f8"), 413, "frame-too-large", "depth"),
        "npz-bomb-rgb": (npz_bomb(a, "rgb", (60_000, 60_000, 3), "|u1"), 413, "frame-too-large", "rgb"),
        "npz-bomb-names": (npz_bomb(a, "instance_names", (10**9,), "<U300"), 413, "frame-too-large",
                           "instance_names"),
        "no-segmentation": (npz(**{k: v for k, v in a.items() if k not in seg}), 422, "no-segmentation",
                            "instance_ids"),
    }


CASES = ["not-an-npz", "truncated", "pickled-object-array", "depth-in-millimetres", "depth-nan", "depth-negative",
         "depth-3d", "rgb-shape", "rgb-dtype", "ids-shape", "intrinsics-shape", "extrinsics-not-a-pose",
         "missing-intrinsics", "unknown-array", "name-not-a-local-name", "unnamed-instances", "too-many-pixels",
         "npz-bomb-depth", "npz-bomb-rgb", "npz-bomb-names", "no-segmentation"]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_a_hostile_frame_is_refused_naming_the_array_and_changes_nothing(server, client, frames, cam, tmp_path,
                                                                         case):
    if case == "no-segmentation" and os.environ.get("AFFORDKB_OWLV2"):
        pytest.skip("OWLv2 weights are configured: a frame without segmentation is perceived")
    marker = str(tmp_path / "unpickled")
    body, status, kind, part = hostile(frames.arrays, marker)[case]
    on_file = server.store / "affordkb-frames" / cam
    before, frame_before = scene_text(client, cam), (on_file / "frame.npz").read_bytes()
    problem = assert_problem(post_frame(client, cam, body), status, kind)
    assert problem["part"] == part and problem["detail"].startswith(part), problem
    assert scene_text(client, cam) == before
    assert sorted(p.name for p in on_file.iterdir()) == ["frame.npz"]
    assert (on_file / "frame.npz").read_bytes() == frame_before
    # ... nor does it make a scene of an id that had none.
    problem = assert_problem(post_frame(client, f"none-{case}", body), status, kind)
    assert_problem(client.get(f"/scenes/none-{case}"), 404, "scene-not-found")
    assert not (server.store / "affordkb-frames" / f"none-{case}").exists()
    assert not os.path.exists(marker)


@pytest.mark.slow
def test_the_scene_still_plans_after_the_hostile_frames(client, cam):
    plan_parts(client, cam)


# ---------------------------------------------------------------------- crashes, by hand (api.frame_files)
@pytest.fixture
def on_disk(tmp_path):
    store = Store(directory=tmp_path / "store")
    store.load("kitchen", data=KITCHEN, format="turtle")
    yield store, FrameFiles(tmp_path / "store")
    store.close()


def test_a_crash_before_the_commit_point_undoes_the_frame(on_disk):
    store, files = on_disk
    files.begin("kitchen", b"frame one", store)
    files.commit("kitchen")
    before = store.triples("kitchen")
    files.begin("kitchen", b"frame two", store)
    store.replace("kitchen", [], source="the frame's write")  # committed, then the server dies
    FrameFiles(files.root.parent).recover(store)
    assert store.triples("kitchen") == before
    assert files.frame("kitchen") == b"frame one" and sorted(p.name for p in files.folder("kitchen").iterdir()) == [
        "frame.npz"]


def test_a_crash_after_the_commit_point_keeps_the_frame(on_disk):
    store, files = on_disk
    files.begin("kitchen", b"frame one", store)
    (files.folder("kitchen") / "undo.nt").unlink()  # the commit point passed; next.npz not yet renamed
    files.recover(store)
    assert files.frame("kitchen") == b"frame one" and files.scenes() == {"kitchen"}


def test_a_crash_while_a_frame_creates_a_scene_drops_it(on_disk):
    store, files = on_disk
    files.begin("new", b"frame", store)
    store.load("new", data=KITCHEN, format="turtle")
    files.recover(store)
    assert not store.has_scene("new") and not files.folder("new").exists()


def test_a_frame_left_by_a_crash_during_a_delete_goes(on_disk):
    store, files = on_disk
    files.begin("kitchen", b"frame", store)
    files.commit("kitchen")
    store.drop("kitchen")  # the DELETE's drop, then the server dies before the folder goes
    files.recover(store)
    assert files.scenes() == set() and not files.folder("kitchen").exists()


def test_a_failed_write_of_an_rdf_scene_leaves_no_frame(on_disk):
    store, files = on_disk
    before = store.triples("kitchen")
    files.begin("kitchen", b"frame", store)
    files.abort("kitchen")
    assert store.triples("kitchen") == before and not files.folder("kitchen").exists()
