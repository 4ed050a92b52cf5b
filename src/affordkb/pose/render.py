"""Depth images of a mesh by a z-buffer in numpy: what VSD compares, and a check that a pose explains a view.

Conventions, the same as the repository's cameras (``sim.camera``, ``perception.frame``):

- OpenCV camera frame: x right, y down, z along the view; depth is z, in metres, 0 where the mesh is not seen.
- ``extrinsics`` is the 4x4 camera-to-world pose, ``intrinsics`` the 3x3 pinhole matrix.
- Pixel (u, v) has its centre at image coordinates (u + 0.5, v + 0.5), so a rendered pixel back-projects with
  x = (u + 0.5 - cx) * z / fx onto the surface it was rendered from.

Each triangle is rasterised over its bounding box, all triangles at once (vectorised, in chunks that bound
memory): a pixel is covered when its centre lies inside the triangle (edges included), its depth is interpolated
from the vertices, and the nearest surface wins. The interpolation is of 1/z, which is affine in image
coordinates for a planar triangle; interpolating z itself would bend a tilted plane. Both faces of a triangle
are drawn (no back-face culling), so open meshes such as planes render from either side.

Triangles reaching behind the camera are *clipped* against the plane z = ``near`` (``NEAR_M`` by default), not
skipped: a floor or a table top that extends behind the camera still renders where it is in front.

Speed, measured on one core (``taskset -c 1``, Python 3.11, numpy 1.26), median of 30 renders at 256 x 256: a UV
sphere of 2112 faces covering 9 % of the image 3-4 ms, 37 % 14-19 ms, the whole image (2 cm in front of the
camera) 55-62 ms; 2 triangles covering the whole image 8-9 ms. The budget was 0.5 s.
"""

from __future__ import annotations

import numpy as np

# Near clipping plane: geometry closer to the camera centre than this (metres) is cut away; it only has to keep
# 1/z finite, and no camera of ours sees anything nearer than a millimetre.
NEAR_M = 1e-3
# Barycentric tolerance: a pixel centre exactly on an edge shared by two triangles is kept by both, so rounding
# in the edge functions cannot leave a hole along the edge.
_EDGE_EPS = 1e-9
# At most about this many (triangle, pixel) candidates are tested at once, which bounds the temporaries to
# about 100 MB (some 100 bytes per candidate) however large the triangles are on screen.
_CHUNK_SAMPLES = 1 << 20


def _matrix(name: str, value, shape: tuple[int, int]) -> np.ndarray:
    m = np.asarray(value, dtype=float)
    if m.shape != shape:
        raise ValueError(f"{name} must be a {shape[0]}x{shape[1]} matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be finite")
    return m


def _image_shape(shape) -> tuple[int, int]:
    s = tuple(int(x) for x in shape)
    if len(s) != 2 or min(s) < 1:
        raise ValueError(f"shape must be (height, width) with both positive, got {tuple(shape)}")
    return s


def _mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be an Nx3 array, got shape {v.shape}")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must be an Mx3 array of vertex indices, got shape {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces index vertices 0..{len(v) - 1}, got {f.min()}..{f.max()}")
    return v, f.astype(np.intp)


def _cut(a: np.ndarray, b: np.ndarray, near: float) -> np.ndarray:
    """The point where segment a-b crosses z = near (a and b on opposite sides)."""
    s = (near - a[:, 2]) / (b[:, 2] - a[:, 2])
    return a + s[:, None] * (b - a)


def _roll_first(tris: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Each triangle's vertices cycled so that vertex ``first`` comes first (keeps the winding)."""
    order = (first[:, None] + np.arange(3)) % 3
    return np.take_along_axis(tris, order[:, :, None], axis=1)


def clip_near(tris: np.ndarray, near: float = NEAR_M) -> np.ndarray:
    """Camera-frame triangles (M, 3, 3) cut to the half-space z > near: a triangle with one vertex in front
    becomes a smaller triangle, one with two in front a quad (two triangles), none in front is dropped."""
    inside = tris[:, :, 2] > near
    count = inside.sum(axis=1)
    out = [tris[count == 3]]

    one = tris[count == 1]
    if len(one):
        a, b, c = _roll_first(one, np.argmax(inside[count == 1], axis=1)).transpose(1, 0, 2)
        out.append(np.stack([a, _cut(a, b, near), _cut(a, c, near)], axis=1))

    two = tris[count == 2]
    if len(two):
        o, p, q = _roll_first(two, np.argmin(inside[count == 2], axis=1)).transpose(1, 0, 2)
        op, qo = _cut(o, p, near), _cut(q, o, near)
        out.append(np.stack([op, p, q], axis=1))
        out.append(np.stack([op, q, qo], axis=1))
    return np.concatenate(out, axis=0)


def _raster_setup(tris: np.ndarray, K: np.ndarray, h: int, w: int):
    """Per triangle: the pixel bounding box and the affine coefficients of two barycentrics and of 1/z in pixel
    index coordinates (pixel u's centre at x = u, i.e. image coordinate minus 0.5)."""
    z = tris[:, :, 2]
    img = tris @ K.T
    x = img[:, :, 0] / img[:, :, 2] - 0.5
    y = img[:, :, 1] / img[:, :, 2] - 0.5
    (x0, x1, x2), (y0, y1, y2) = x.T, y.T
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)

    u0 = np.maximum(np.ceil(x.min(axis=1)), 0)
    u1 = np.minimum(np.floor(x.max(axis=1)), w - 1)
    v0 = np.maximum(np.ceil(y.min(axis=1)), 0)
    v1 = np.minimum(np.floor(y.max(axis=1)), h - 1)
    keep = (area != 0) & (u1 >= u0) & (v1 >= v0) & np.isfinite(area)

    with np.errstate(divide="ignore", invalid="ignore"):
        # w_i = A_i x + B_i y + C_i: the edge function opposite vertex i over twice the area.
        a0, b0, c0 = (y1 - y2) / area, (x2 - x1) / area, (x1 * y2 - x2 * y1) / area
        a1, b1, c1 = (y2 - y0) / area, (x0 - x2) / area, (x2 * y0 - x0 * y2) / area
    a2, b2, c2 = -a0 - a1, -b0 - b1, 1.0 - c0 - c1
    inv = 1.0 / z
    iz = np.stack([a0 * inv[:, 0] + a1 * inv[:, 1] + a2 * inv[:, 2],
                   b0 * inv[:, 0] + b1 * inv[:, 1] + b2 * inv[:, 2],
                   c0 * inv[:, 0] + c1 * inv[:, 1] + c2 * inv[:, 2]], axis=1)
    bary = np.stack([a0, b0, c0, a1, b1, c1], axis=1)
    box = np.stack([u0, u1, v0, v1], axis=1).astype(np.int64)
    return box[keep], bary[keep], iz[keep]


def _rasterise_chunk(box, bary, iz, inv_depth: np.ndarray, w: int) -> None:
    """Tests every pixel centre in each triangle's box and keeps the largest 1/z (nearest) per pixel."""
    bw = box[:, 1] - box[:, 0] + 1
    counts = bw * (box[:, 3] - box[:, 2] + 1)
    tri = np.repeat(np.arange(len(box)), counts)
    k = np.arange(tri.size) - np.repeat(np.cumsum(counts) - counts, counts)
    px = (box[tri, 0] + k % bw[tri]).astype(float)
    py = (box[tri, 2] + k // bw[tri]).astype(float)
    b = bary[tri]
    w0 = b[:, 0] * px + b[:, 1] * py + b[:, 2]
    w1 = b[:, 3] * px + b[:, 4] * py + b[:, 5]
    inside = (w0 >= -_EDGE_EPS) & (w1 >= -_EDGE_EPS) & (1.0 - w0 - w1 >= -_EDGE_EPS)
    c = iz[tri[inside]]
    values = c[:, 0] * px[inside] + c[:, 1] * py[inside] + c[:, 2]
    pixel = py[inside].astype(np.int64) * w + px[inside].astype(np.int64)
    np.maximum.at(inv_depth, pixel, values)


def _chunks(counts: np.ndarray, limit: int):
    """Slices of consecutive triangles whose candidate pixels add up to about ``limit`` (one large triangle
    may exceed it alone)."""
    ends = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + limit, side="right")), start + 1)
        yield slice(start, stop)
        start = stop


def render_depth(vertices, faces, T_world_object, intrinsics, extrinsics, shape, near: float = NEAR_M) -> np.ndarray:
    """Depth image (H, W) of a mesh posed in the world, seen by a pinhole camera; 0 where the mesh is not seen.

    ``vertices`` (N, 3) and ``faces`` (M, 3) are the mesh in its object frame, ``T_world_object`` its 4x4 pose,
    ``intrinsics`` the 3x3 pinhole matrix, ``extrinsics`` the 4x4 camera-to-world pose (OpenCV axes), ``shape``
    (height, width). Depth is along the optical axis in metres; parts nearer than ``near`` are clipped away.
    """
    v, f = _mesh(vertices, faces)
    T_wo = _matrix("T_world_object", T_world_object, (4, 4))
    K = _matrix("intrinsics", intrinsics, (3, 3))
    T_wc = _matrix("extrinsics", extrinsics, (4, 4))
    h, w = _image_shape(shape)
    if not np.isfinite(near) or near <= 0:
        raise ValueError(f"near must be a positive distance, got {near!r}")

    T_co = np.linalg.inv(T_wc) @ T_wo
    cam = v @ T_co[:3, :3].T + T_co[:3, 3]
    tris = clip_near(cam[f], near)
    box, bary, iz = _raster_setup(tris, K, h, w)

    inv_depth = np.zeros(h * w)
    counts = (box[:, 1] - box[:, 0] + 1) * (box[:, 3] - box[:, 2] + 1)
    for part in _chunks(counts, _CHUNK_SAMPLES):
        _rasterise_chunk(box[part], bary[part], iz[part], inv_depth, w)
    depth = np.zeros(h * w)
    seen = inv_depth > 0
    depth[seen] = 1.0 / inv_depth[seen]
    return depth.reshape(h, w)


def mask_of(depth) -> np.ndarray:
    """Where a depth image shows something: finite and positive depth (a rendered 0 means "not seen")."""
    d = np.asarray(depth, dtype=float)
    return np.isfinite(d) & (d > 0)
