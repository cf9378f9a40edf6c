"""Closest points on the outer mesh and their barycentric coordinates (paper §V-B, eq. 21).

For every target point ``q_i`` we find the closest point ``x_m,i`` of the triangle mesh
``phi_K(x)`` and its barycentric coordinates ``b_i`` (three weights in ``[0, 1]`` summing to
one on the vertices of the winning face), so that ``x_m,i = sum_j b_ij p_j``. Stacked, they
form the sparse matrix ``B`` with ``B x = x_m`` (eq. 21).

Three exact paths compute the same answer; each first picks the face of every point
with a fast expanded-dot-product kernel (BLAS products, elementwise regions), then
recomputes the winner's barycentric coordinates and distance exactly:

- ``"brute"``: every point against every face, in chunks (the paper's all-faces loop
  without the Python loop). Fine for a robot's small hull.
- ``"prune"``: the nearest mesh vertex (a k-d tree) bounds the distance by ``u``; only
  faces whose bounding sphere comes within ``u`` of the point are evaluated.
- ``"grid"``: points are binned in voxels; for a voxel with centre ``z`` and
  half-diagonal ``rho`` only faces within ``d_min(z) + 2 rho`` of ``z`` can be closest to
  any of its points, so each voxel's short candidate list is shared by all its points.

``"auto"`` takes ``"brute"`` up to :data:`BRUTE_MAX_PAIRS` point-face pairs, beyond that
``"grid"`` with many points per face and ``"prune"`` otherwise. Ties between faces at equal
distance (a closest point on a shared edge or vertex) may pick different faces in different
paths; the closest point, the distance and ``B x`` agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..errors import InputError

__all__ = ["B_matrix", "Projection", "barycentric_matrix", "closest_points", "closest_points_on_triangles"]

#: ``"auto"`` uses the brute-force path up to this many point-face pairs; beyond, the grid
#: path when there are at least this many points per face (voxels then hold many points and
#: share their candidate lists), else the pruned path (see benchmarks/bench_morph.py).
BRUTE_MAX_PAIRS = 100_000
GRID_MIN_POINTS_PER_FACE = 20
GRID_MIN_FACES = 80  # pyramid34 (62 faces, 2,000 points) is faster pruned; octet-2x2x2 (96) by the grid
#: Point-face pairs evaluated at once: the kernel's ~30 temporaries then stay in cache
#: (and below malloc's mmap threshold); 8k pairs measured 2-5x faster than 64k.
_CHUNK_PAIRS = 1 << 13


@dataclass(frozen=True)
class Projection:
    """Closest points of target points on a triangle mesh.

    Attributes
    ----------
    face : ndarray, shape (k,), int64
        Index (into the mesh's ``faces``) of the face holding each closest point.
    bary : ndarray, shape (k, 3)
        Barycentric coordinates on that face's three vertices; each row in ``[0, 1]``,
        summing to one.
    points : ndarray, shape (k, 3)
        The closest points ``x_m`` (m).
    sqdist : ndarray, shape (k,)
        Squared distances ``||q_i - x_m,i||^2`` (m^2).
    """

    face: np.ndarray
    bary: np.ndarray
    points: np.ndarray
    sqdist: np.ndarray


def _dot3(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise dot product over the last axis (3), summed in order like einsum, faster."""
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def closest_points_on_triangles(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of triangle ``(a, b, c)`` to ``p``, elementwise over leading axes.

    Inside the triangle's prism the answer is the plane projection; otherwise it lies on
    one of the three edges, so the nearest of the three segment projections is taken.
    Degenerate (zero-area) triangles are handled by the segment branch.

    Parameters
    ----------
    p, a, b, c : ndarray, shape (..., 3)
        Broadcast together.

    Returns
    -------
    bary : ndarray, shape (..., 3)
        Weights on ``a``, ``b``, ``c``.
    sqdist : ndarray, shape (...)
        Squared distance from ``p`` to the closest point.
    """
    ab = b - a
    ac = c - a
    ap = p - a
    d00 = _dot3(ab, ab)
    d01 = _dot3(ab, ac)
    d11 = _dot3(ac, ac)
    d1 = _dot3(ab, ap)
    d2 = _dot3(ac, ap)
    denom = d00 * d11 - d01 * d01
    ok = denom > 1e-30 * (d00 * d11 + 1e-300)  # a numerically nonzero area
    safe = np.where(ok, denom, 1.0)
    v = (d11 * d1 - d01 * d2) / safe
    w = (d00 * d2 - d01 * d1) / safe
    u = 1.0 - v - w
    inside = ok & (u >= 0.0) & (v >= 0.0) & (w >= 0.0)
    # segments: ab with t_ab, ac with t_ac, bc with t_bc
    app = _dot3(ap, ap)
    t_ab = np.clip(d1 / np.where(d00 > 0, d00, 1.0), 0.0, 1.0)
    t_ac = np.clip(d2 / np.where(d11 > 0, d11, 1.0), 0.0, 1.0)
    bc = c - b
    bp = ap - ab
    d_bc = _dot3(bc, bc)
    bcp = _dot3(bc, bp)
    t_bc = np.clip(bcp / np.where(d_bc > 0, d_bc, 1.0), 0.0, 1.0)
    # |ap - t ab|^2 = app - 2 t d1 + t^2 d00, and likewise; clamp round-off below zero
    s_ab = app - 2.0 * t_ab * d1 + t_ab * t_ab * d00
    s_ac = app - 2.0 * t_ac * d2 + t_ac * t_ac * d11
    bpp = _dot3(bp, bp)
    s_bc = bpp - 2.0 * t_bc * bcp + t_bc * t_bc * d_bc
    best = np.argmin(np.stack([s_ab, s_ac, s_bc]), axis=0)
    zero = np.zeros_like(t_ab)
    bary_edge = np.where(
        (best == 0)[..., None],
        np.stack([1.0 - t_ab, t_ab, zero], axis=-1),
        np.where(
            (best == 1)[..., None],
            np.stack([1.0 - t_ac, zero, t_ac], axis=-1),
            np.stack([zero, 1.0 - t_bc, t_bc], axis=-1),
        ),
    )
    s_edge = np.minimum(np.minimum(s_ab, s_ac), s_bc)
    bary = np.where(inside[..., None], np.stack([u, v, w], axis=-1), bary_edge)
    # inside: distance to the plane, from the projected point directly (no cancellation)
    proj = a + v[..., None] * ab + w[..., None] * ac
    diff = p - proj
    s_in = _dot3(diff, diff)
    sq = np.where(inside, s_in, np.maximum(s_edge, 0.0))
    return bary, sq


class _Faces:
    """Per-face quantities of the distance kernel, computed once per projection.

    ``vec`` packs the vectors ``ab, ac, n (unit normal), a`` as ``(4, 3, f)``; ``sc`` the
    twelve scalars the closest-point regions need as ``(12, f)``. A point-face pair then
    costs four dot products (one matrix product over all faces, or a gather) and
    elementwise work only.
    """

    def __init__(self, tri: np.ndarray) -> None:
        a = tri[:, 0]
        ab = tri[:, 1] - a
        ac = tri[:, 2] - a
        d00 = np.einsum("ij,ij->i", ab, ab)
        d01 = np.einsum("ij,ij->i", ab, ac)
        d11 = np.einsum("ij,ij->i", ac, ac)
        denom = d00 * d11 - d01 * d01
        ok = denom > 1e-24 * (d00 * d11) + 1e-300  # numerically nonzero area
        nrm = np.cross(ab, ac)
        n = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
        dbc = d00 - 2.0 * d01 + d11  # |c - b|^2

        def inv(x: np.ndarray) -> np.ndarray:
            return 1.0 / np.where(x > 0, x, 1.0)

        self.n_faces = len(tri)
        self.vec = np.ascontiguousarray(np.stack([ab, ac, n, a]).transpose(0, 2, 1))  # (4, 3, f)
        self.stack = np.ascontiguousarray(self.vec.transpose(1, 0, 2).reshape(3, -1))  # (3, 4f)
        self.sc = np.ascontiguousarray(
            np.stack(
                [
                    np.einsum("ij,ij->i", ab, a),
                    np.einsum("ij,ij->i", ac, a),
                    np.einsum("ij,ij->i", n, a),
                    np.einsum("ij,ij->i", a, a),
                    d00,
                    d01,
                    d11,
                    np.where(ok, inv(np.where(ok, denom, 1.0)), 0.0),
                    inv(d00),
                    inv(d11),
                    dbc,
                    inv(dbc),
                ]
            )
        )
        self.ok = ok
        # the pair kernel's per-face inputs (ab, ac, n, a, the twelve scalars) as contiguous
        # 1-D rows: 24 one-dimensional gathers beat strided fancy indexing of (4, 3, f)
        self.rows = list(np.ascontiguousarray(np.concatenate([self.vec.reshape(12, -1), self.sc])))

    def sqdist_all(self, q: np.ndarray) -> np.ndarray:
        """Squared distances ``(k, f)`` of points ``q (k, 3)`` to every face."""
        f = self.n_faces
        G = q @ self.stack
        d = [G[:, i * f : (i + 1) * f] for i in range(4)]
        qq = np.einsum("ij,ij->i", q, q)[:, None]
        return self._regions(d, [row[None, :] for row in self.sc], qq, self.ok[None, :])

    def sqdist_pairs(self, q: np.ndarray, face: np.ndarray) -> np.ndarray:
        """Squared distances ``(P,)`` of points ``q (P, 3)`` to faces ``face (P,)``."""
        if len(face) > _CHUNK_PAIRS:
            out = np.empty(len(face))
            for s in range(0, len(face), _CHUNK_PAIRS):  # cache-sized chunks of pairs
                out[s : s + _CHUNK_PAIRS] = self._pairs(q[s : s + _CHUNK_PAIRS], face[s : s + _CHUNK_PAIRS])
            return out
        return self._pairs(q, face)

    def _pairs(self, q: np.ndarray, face: np.ndarray) -> np.ndarray:
        T = [row.take(face) for row in self.rows]
        qT = np.ascontiguousarray(q.T)
        D = [T[3 * i] * qT[0] + T[3 * i + 1] * qT[1] + T[3 * i + 2] * qT[2] for i in range(4)]
        qq = qT[0] * qT[0] + qT[1] * qT[1] + qT[2] * qT[2]
        return self._regions(D, T[12:], qq, self.ok.take(face))

    @staticmethod
    def _regions(d: list[np.ndarray], sc: list[np.ndarray], qq: np.ndarray, ok: np.ndarray) -> np.ndarray:
        # Round-off ~ eps * |q|^2 of the expanded dot products is fine for choosing the face
        # (callers centre the points and recompute the winner exactly).
        aba, aca, na, aa, d00, d01, d11, inv_den, inv00, inv11, dbc, invbc = sc
        d1 = d[0] - aba
        d2 = d[1] - aca
        dn = d[2] - na
        app = qq - 2.0 * d[3] + aa
        v = (d11 * d1 - d01 * d2) * inv_den
        w = (d00 * d2 - d01 * d1) * inv_den
        inside = ok & (v >= 0.0) & (w >= 0.0) & (v + w <= 1.0)
        t = np.clip(d1 * inv00, 0.0, 1.0)
        s = app - t * (2.0 * d1 - t * d00)  # edge ab
        t = np.clip(d2 * inv11, 0.0, 1.0)
        np.minimum(s, app - t * (2.0 * d2 - t * d11), out=s)  # edge ac
        e = d2 - d1 - d01 + d00  # (c - b) . (p - b)
        t = np.clip(e * invbc, 0.0, 1.0)
        np.minimum(s, app - 2.0 * d1 + d00 - t * (2.0 * e - t * dbc), out=s)  # edge bc
        return np.where(inside, dn * dn, s)


def _brute(q: np.ndarray, fd: _Faces) -> np.ndarray:
    k, f = len(q), fd.n_faces
    face = np.empty(k, dtype=np.int64)
    step = max(1, _CHUNK_PAIRS // max(f, 1))
    for s in range(0, k, step):  # loop over chunks of points, not points
        face[s : s + step] = np.argmin(fd.sqdist_all(q[s : s + step]), axis=1)
    return face


def _segment_argmin(pt: np.ndarray, fc: np.ndarray, ss: np.ndarray, k: int) -> np.ndarray:
    """Per point, the face of its smallest value; ``pt`` is sorted and covers every point.

    Ties go to the smallest face index, so the answer is deterministic and does not depend
    on the order of a point's candidates.
    """
    starts = np.flatnonzero(np.r_[True, pt[1:] != pt[:-1]])
    if len(starts) != k:
        raise AssertionError("projection: a target point has no candidate face")  # pragma: no cover
    mins = np.minimum.reduceat(ss, starts)
    hit = np.flatnonzero(ss <= mins[pt])
    face = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(face, pt[hit], fc[hit])
    return face


def _prune(q: np.ndarray, tri: np.ndarray, fd: _Faces, corners: np.ndarray) -> np.ndarray:
    """Exact nearest faces, evaluating only faces that can beat the nearest mesh vertex.

    The nearest vertex (distance u) lies on the mesh, so the closest face f* has
    ``d(q, f*) <= u``; a face whose bounding sphere (centroid c, radius r) satisfies
    ``|q - c| - r > u`` cannot be it. The test is one matrix product over all faces.
    """
    k = len(q)
    u, _ = cKDTree(corners).query(q)
    centroid = tri.mean(axis=1)
    radius = np.sqrt(np.max(np.sum((tri - centroid[:, None, :]) ** 2, axis=2), axis=1))
    cc = np.einsum("ij,ij->i", centroid, centroid)
    qq = np.einsum("ij,ij->i", q, q)
    scale = float(np.max(cc)) + float(np.max(qq)) + 1e-300
    f = len(tri)
    step = max(1, _CHUNK_PAIRS // max(f, 1))
    pts, fcs = [], []
    for s in range(0, k, step):  # chunks of points
        d2 = qq[s : s + step, None] - 2.0 * (q[s : s + step] @ centroid.T) + cc[None, :]
        lim = u[s : s + step, None] + radius[None, :]
        # slack covers the round-off of the expanded |q - c|^2
        r, c = np.nonzero(d2 <= lim * lim + 1e-12 * scale)
        pts.append(r + s)
        fcs.append(c)
    pt = np.concatenate(pts)
    fc = np.concatenate(fcs)
    return _segment_argmin(pt, fc, fd.sqdist_pairs(q[pt], fc), k)


def _grid(q: np.ndarray, tri: np.ndarray, fd: _Faces, cell: float | None = None) -> np.ndarray:
    """Exact nearest faces through a voxel grid over the points.

    For a cell with centre z and half-diagonal rho, every point q of the cell has
    ``d(q, f*) <= d(z, f_z) + rho`` for its best face f*, hence ``d(z, f*) <= d_min(z) + 2 rho``:
    the faces within that distance of the centre are the cell's only candidates. Each point
    then tightens its own list: with ``u = d(q, f_z)`` (an upper bound of ``d(q, f*)``) and
    ``r = |q - z|``, a face with ``d(z, f) - r > u`` is farther than ``f_z`` (triangle
    inequality), so it is dropped before the exact pair kernel (about 3x fewer pairs).
    """
    k = len(q)
    if cell is None:
        # about one cell per face edge: short candidate lists, a few hundred cells
        edge = np.sqrt(np.median(fd.sc[4]))
        cell = max(0.5 * edge, float(np.ptp(q, axis=0).max()) / 64.0, 1e-12)
    lo = q.min(axis=0)
    ijk = np.floor((q - lo) / cell).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    ukey, inv = np.unique(key, return_inverse=True)
    uijk = np.column_stack([ukey // (dims[1] * dims[2]), (ukey // dims[2]) % dims[1], ukey % dims[2]])
    centre = lo + (uijk + 0.5) * cell
    rho = 0.5 * np.sqrt(3.0) * cell
    nc, f = len(centre), fd.n_faces
    step = max(1, _CHUNK_PAIRS // max(f, 1))
    cand_rows, cand_cols, cand_d = [], [], []
    best = np.empty(nc, dtype=np.int64)
    for s in range(0, nc, step):  # chunks of cells
        d = np.sqrt(np.maximum(fd.sqdist_all(centre[s : s + step]), 0.0))
        best[s : s + step] = np.argmin(d, axis=1)
        # slack for the kernel's round-off (~eps |z|^2, centred coordinates)
        lim = d.min(axis=1, keepdims=True) + 2.0 * rho * (1.0 + 1e-9) + 1e-9 * cell
        r, c = np.nonzero(d <= lim)
        cand_rows.append(r + s)
        cand_cols.append(c)
        cand_d.append(d[r, c])
    crow = np.concatenate(cand_rows)
    ccol = np.concatenate(cand_cols)
    cdist = np.concatenate(cand_d)
    # each cell's list by increasing d(z, f): a point's surviving faces are then a prefix
    order = np.lexsort((cdist, crow))
    crow, ccol, cdist = crow[order], ccol[order], cdist[order]
    counts = np.bincount(crow, minlength=nc)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # per-point pruning; the slack (1e-6 cell) exceeds the kernel's round-off in the distances
    u = np.sqrt(np.maximum(fd.sqdist_pairs(q, best[inv]), 0.0))
    r_pt = np.sqrt(np.einsum("ij,ij->i", q - centre[inv], q - centre[inv]))
    thr = u + r_pt + 1e-6 * cell
    # prefix length by one search over the keys "cell + d / scale" (d / scale <= 1/2; the
    # search's own round-off, ~1e-16 nc scale, is far inside the slack above)
    scale = 2.0 * float(cdist.max(initial=0.0)) + 1e-300
    keys = crow + cdist / scale
    n_keep = np.searchsorted(keys, inv + np.minimum(thr / scale + 1e-9, 0.75), side="right") - start[inv]
    n_keep = np.maximum(n_keep, 1)
    pt = np.repeat(np.arange(k), n_keep)
    offs = np.arange(len(pt)) - np.repeat(np.cumsum(n_keep) - n_keep, n_keep)
    fc = ccol[start[inv][pt] + offs]
    ss = fd.sqdist_pairs(q[pt], fc)
    return _segment_argmin(pt, fc, ss, k)


def closest_points(
    targets: np.ndarray, positions: np.ndarray, faces: np.ndarray, *, method: str = "auto"
) -> Projection:
    """Closest point on the mesh and its barycentric coordinates for every target (eq. 21).

    Parameters
    ----------
    targets : ndarray, shape (k, 3)
        Target points q (m).
    positions : ndarray, shape (n, 3)
        Robot vertex positions (m).
    faces : ndarray, shape (f, 3), int
        Mesh triangles as indices into ``positions``.
    method : {"auto", "brute", "prune", "grid"}

    Returns
    -------
    Projection
    """
    q = np.asarray(targets, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if len(F) == 0:
        raise InputError("outer mesh: has no faces to project onto")
    tri = np.asarray(positions, dtype=np.float64)[F]
    # centre the coordinates: the kernel's expanded dot products lose ~eps * |q|^2
    origin = tri.reshape(-1, 3).mean(axis=0)
    tri_c = tri - origin
    q_c = q - origin
    fd = _Faces(tri_c)
    if method == "auto":
        if len(F) * len(q) <= BRUTE_MAX_PAIRS:
            method = "brute"
        else:
            many = len(F) >= GRID_MIN_FACES and len(q) >= GRID_MIN_POINTS_PER_FACE * len(F)
            method = "grid" if many else "prune"
    if method == "brute":
        face = _brute(q_c, fd)
    elif method == "prune":
        face = _prune(q_c, tri_c, fd, np.asarray(positions, dtype=np.float64)[np.unique(F)] - origin)
    elif method == "grid":
        face = _grid(q_c, tri_c, fd)
    else:
        raise InputError(f"projection method {method!r}: expected 'auto', 'brute', 'prune' or 'grid'")
    win = tri[face]
    bary, sq = closest_points_on_triangles(q, win[:, 0], win[:, 1], win[:, 2])
    pts = np.einsum("ij,ijk->ik", bary, win)
    return Projection(face=face, bary=bary, points=pts, sqdist=sq)


def barycentric_matrix(faces: np.ndarray, projection: Projection, n_vertices: int) -> sp.csr_matrix:
    """Per-vertex weights ``B_v`` of shape ``(k, n)``: ``B_v @ positions = x_m`` ``(k, 3)``."""
    k = len(projection.face)
    cols = np.asarray(faces, dtype=np.int64)[projection.face].reshape(-1)
    return sp.csr_matrix((projection.bary.reshape(-1), cols, np.arange(0, 3 * k + 1, 3)), shape=(k, n_vertices))


def B_matrix(faces: np.ndarray, projection: Projection, n_vertices: int) -> sp.csr_matrix:
    """The matrix B of eq. 21 in the state's vertex-major ordering: ``B @ x = x_m.reshape(-1)``.

    ``B = B_v (x) I_3`` has shape ``(3k, 3n)``: row ``3 i + c`` holds coordinate ``c`` of
    ``x_m,i`` as the barycentric combination of coordinate ``c`` of the face's vertices.
    (The paper's ``b_i^T x = x_m,i`` per point is this with the coordinates stacked.)

    Parameters
    ----------
    faces : ndarray, shape (f, 3), int
    projection : Projection
        From :func:`closest_points` on the same faces.
    n_vertices : int
        ``n``, so that B has ``3 n`` columns.

    Returns
    -------
    B : scipy.sparse.csr_matrix, shape (3k, 3n)
    """
    k = len(projection.face)
    verts = np.asarray(faces, dtype=np.int64)[projection.face]  # (k, 3)
    cols = (3 * verts[:, None, :] + np.arange(3)[None, :, None]).reshape(-1)  # row 3i+c: 3 v_j + c
    vals = np.repeat(projection.bary[:, None, :], 3, axis=1).reshape(-1)
    return sp.csr_matrix((vals, cols, np.arange(0, 9 * k + 1, 3)), shape=(3 * k, 3 * n_vertices))
