"""Bodies of POST /scenes/{id}/frames: the .npz that RGBDFrame.save writes, read from bytes as hostile input.

Nothing is unpickled and nothing big is allocated before it is known to fit: every array's npy header (its
dtype and shape) is read and checked against the frame's layout and the limits first, and only then are the
arrays read, each at most the size its checked header says. Every refusal is a Problem naming the array at
fault (the `part`): 400 when the body is not an npz at all, 413 when it claims more pixels or entries than the
limits allow (an "npz bomb": a small file whose header claims a huge array), 422 when an array has the wrong
kind, shape or values.
"""

from __future__ import annotations

import io
import re
import zipfile
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.lib import format as npy

from affordkb.api.models import LOCAL_NAME
from affordkb.api.problems import Problem
from affordkb.api.settings import Limits
from affordkb.perception.frame import FrameError, RGBDFrame

FRAME_MEDIA = ("application/octet-stream", "application/x-npz")
IMAGES = ("depth", "rgb", "instance_ids", "part_ids")  # (H, W, ...) arrays: the pixel limit applies
NAMES = ("instance_names", "part_names")  # 1-D text arrays of "id=name" (or "id=object/part")
ARRAYS = (*IMAGES, "intrinsics", "extrinsics", *NAMES, "time", "camera")
REQUIRED = ("depth", "intrinsics", "extrinsics")
_ID = r"-?[0-9]{1,18}"
_NAME = LOCAL_NAME.strip("^$")
_INSTANCE = re.compile(rf"({_ID})=({_NAME})")
_PART = re.compile(rf"({_ID})=({_NAME})/({_NAME})")
_HEADER_MAX = 10000  # bytes of an npy header (numpy's own default bound)


@dataclass(frozen=True)
class Header:
    dtype: np.dtype
    shape: tuple[int, ...]


def invalid(part: str, detail: str) -> Problem:
    return Problem(422, "invalid-frame", "Invalid frame", f"{part}: {detail}", part=part)


def too_large(part: str, detail: str, limit: int) -> Problem:
    return Problem(413, "frame-too-large", "Frame too large", f"{part}: {detail}", part=part, limit=limit)


def unreadable(part: str, detail: str) -> Problem:
    return Problem(400, "frame-syntax", "Not a frame file",
                   f"{part}: {detail}; send the .npz that RGBDFrame.save writes (numpy.savez_compressed of depth, "
                   "intrinsics, extrinsics and optionally rgb, instance_ids, part_ids, instance_names, part_names, "
                   "time, camera)", part=part)


def frame_problem(e: FrameError) -> Problem:
    """A FrameError (from RGBDFrame.validate or perception) as a 422 naming the array its message names."""
    text = str(e)
    hits = [(text.find(name), name) for name in ARRAYS if re.search(rf"\b{name}\b", text)]
    part = min(hits)[1] if hits else "body"
    return invalid(part, text.removeprefix(f"{part} "))


def read_frame(raw: bytes, limits: Limits) -> RGBDFrame:
    """The frame in `raw` (an npz), checked; raises Problem naming what is wrong (see the module's docstring)."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(raw))
    except (zipfile.BadZipFile, ValueError, OSError) as e:
        raise unreadable("body", f"not an npz (zip) file: {e}") from None
    with archive:
        members = _members(archive)
        headers = {name: _header(archive, member, name) for name, member in members.items()}
        _check_layout(headers, limits)
        arrays = {name: _array(archive, member, name) for name, member in members.items()}
    frame = _frame(arrays, limits)
    try:
        frame.validate()
    except FrameError as e:
        raise frame_problem(e) from None
    return frame


def _members(archive: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    out: dict[str, zipfile.ZipInfo] = {}
    for info in archive.infolist():
        name = info.filename.removesuffix(".npy")
        if not info.filename.endswith(".npy") or name not in ARRAYS:
            raise invalid(info.filename[:100], f"not an array of a frame; a frame holds {', '.join(ARRAYS)} "
                          "(each as NAME.npy in the npz)")
        if name in out:
            raise invalid(name, "the npz holds it twice")
        out[name] = info
    missing = [k for k in REQUIRED if k not in out]
    if missing:
        raise invalid(missing[0], f"missing; a frame needs {', '.join(REQUIRED)}")
    return out


def _header(archive: zipfile.ZipFile, member: zipfile.ZipInfo, name: str) -> Header:
    """The member's dtype and shape from its npy header alone (the data is not read)."""
    try:
        with archive.open(member) as f:
            version = npy.read_magic(f)
            if version == (1, 0):
                shape, _fortran, dtype = npy.read_array_header_1_0(f, max_header_size=_HEADER_MAX)
            elif version == (2, 0):
                shape, _fortran, dtype = npy.read_array_header_2_0(f, max_header_size=_HEADER_MAX)
            else:
                raise ValueError(f"npy format version {version} is not read here (1.0 or 2.0)")
    except (ValueError, EOFError, OSError, RuntimeError, NotImplementedError, zipfile.BadZipFile, zlib.error,
            SyntaxError) as e:
        raise unreadable(name, f"not a readable npy array: {e}") from None
    return Header(dtype, tuple(int(n) for n in shape))


def _dtype(dtype: np.dtype) -> str:
    return "object (pickled Python objects, never loaded here)" if dtype.hasobject else dtype.str


def _kind(h: Header, name: str, kinds: str, what: str) -> None:
    if h.dtype.hasobject or h.dtype.kind not in kinds or h.dtype.fields is not None or h.dtype.subdtype is not None:
        raise invalid(name, f"has dtype {_dtype(h.dtype)}; expected {what}")


def _check_layout(h: dict[str, Header], limits: Limits) -> None:
    """Dtypes, shapes and sizes from the headers, before any array is read."""
    depth = h["depth"]
    if len(depth.shape) != 2 or min(depth.shape) < 1:
        raise invalid("depth", f"has shape {depth.shape}; expected (H, W)")
    rows, cols = depth.shape
    if rows * cols > limits.max_frame_pixels:
        raise too_large("depth", f"has {rows} x {cols} = {rows * cols} pixels; this server takes at most "
                        f"{limits.max_frame_pixels}", limits.max_frame_pixels)
    _kind(depth, "depth", "f", "float16, float32 or float64 metres (convert millimetres: depth / 1000.0)")
    if depth.dtype.itemsize > 8:
        raise invalid("depth", f"has dtype {depth.dtype.str}; expected float16, float32 or float64 metres")
    expected = {"rgb": (rows, cols, 3), "instance_ids": (rows, cols), "part_ids": (rows, cols),
                "intrinsics": (3, 3), "extrinsics": (4, 4), "time": (), "camera": ()}
    for name, shape in expected.items():
        if name in h and h[name].shape != shape:
            size = int(np.prod(h[name].shape, dtype=object))
            if name in IMAGES and size > limits.max_frame_pixels * 3:
                raise too_large(name, f"claims shape {h[name].shape} ({size} values); the depth is {rows} x {cols}",
                                limits.max_frame_pixels)
            why = f"the depth is {rows} x {cols}: expected {shape}" if name in IMAGES else f"expected {shape}"
            raise invalid(name, f"has shape {h[name].shape}; {why}")
    if "rgb" in h and h["rgb"].dtype != np.uint8:
        raise invalid("rgb", f"has dtype {_dtype(h['rgb'].dtype)}; expected uint8")
    for name in ("instance_ids", "part_ids"):
        if name in h:
            _kind(h[name], name, "iu", "an integer type (0: background)")
    for name in ("intrinsics", "extrinsics", "time"):
        if name in h:
            _kind(h[name], name, "fiu", "real numbers")
    if "camera" in h:
        _kind(h["camera"], "camera", "U", "text")
        if h["camera"].dtype.itemsize // 4 > limits.max_frame_name_chars:
            raise invalid("camera", f"is longer than {limits.max_frame_name_chars} characters")
    for name in NAMES:
        if name not in h:
            continue
        x = h[name]
        if len(x.shape) != 1:
            raise invalid(name, f"has shape {x.shape}; expected a list of 'id=name' texts")
        if x.shape[0] > limits.max_frame_names:
            raise too_large(name, f"has {x.shape[0]} entries; this server takes at most {limits.max_frame_names}",
                            limits.max_frame_names)
        if x.shape[0] and (x.dtype.kind != "U" or x.dtype.itemsize // 4 > limits.max_frame_name_chars):
            raise invalid(name, f"has dtype {_dtype(x.dtype)}; expected text of at most "
                          f"{limits.max_frame_name_chars} characters per entry")
        if not x.shape[0]:
            _kind(x, name, "fiuUSb", "text")  # numpy saves an empty list as float64: any plain dtype will do


def _array(archive: zipfile.ZipFile, member: zipfile.ZipInfo, name: str) -> np.ndarray:
    """The member's array, its header already checked (so its size is bounded); never unpickled."""
    try:
        with archive.open(member) as f:
            return npy.read_array(f, allow_pickle=False, max_header_size=_HEADER_MAX)
    except (ValueError, EOFError, OSError, RuntimeError, NotImplementedError, zipfile.BadZipFile, zlib.error) as e:
        raise unreadable(name, f"cannot read its data: {e}") from None


def _frame(a: dict[str, np.ndarray], limits: Limits) -> RGBDFrame:
    instance_names: dict[int, str] = {}
    for text in a.get("instance_names", ()):
        m = _INSTANCE.fullmatch(str(text))
        if m is None:
            raise invalid("instance_names", f"entry {str(text)[:100]!r} is not 'id=name' (a name: {LOCAL_NAME})")
        instance_names[int(m[1])] = m[2]
    part_names: dict[int, tuple[str, str]] = {}
    for text in a.get("part_names", ()):
        m = _PART.fullmatch(str(text))
        if m is None:
            raise invalid("part_names", f"entry {str(text)[:100]!r} is not 'id=object/part' (names: {LOCAL_NAME})")
        part_names[int(m[1])] = (m[2], m[3])
    time = float(a["time"]) if "time" in a else 0.0
    if not np.isfinite(time):
        raise invalid("time", f"is {time}; expected a finite number of seconds")
    depth = a["depth"]
    if np.isnan(depth).any():
        raise invalid("depth", f"has {int(np.isnan(depth).sum())} NaN pixels; mark missing depth with 0 or inf")
    for name in ("intrinsics", "extrinsics"):
        if not np.isfinite(a[name]).all():
            raise invalid(name, "has values that are not finite")
    return RGBDFrame(depth=depth, intrinsics=a["intrinsics"].astype(float), extrinsics=a["extrinsics"].astype(float),
                     rgb=a.get("rgb"), instance_ids=a.get("instance_ids"), part_ids=a.get("part_ids"),
                     instance_names=instance_names, part_names=part_names, time=time,
                     camera=str(a["camera"]) if "camera" in a else "")
