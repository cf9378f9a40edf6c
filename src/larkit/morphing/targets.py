"""Target shapes for morphing (paper §V): point clouds, sampled meshes, built-in cube and L.

A target is a point cloud ``q`` of shape ``(k, 3)`` in metres. It comes from

- a point-cloud file: ``.npy`` (an ``(k, 3)`` array), ``.xyz`` / ``.txt`` (whitespace
  columns x y z, extra columns ignored), ``.csv`` (comma columns, an optional header line),
  or a ``.ply`` without faces;
- a mesh file (``.stl``, ``.obj``, ``.ply`` with faces, ``.off``): points sampled uniformly
  over its surface (area weighted, seeded, so the same file and seed give the same points);
- a built-in name: ``cube`` (the unit cube's surface) or ``l-shape`` (an L profile
  ``2 x 2`` with unit thickness, extruded 1 deep, standing on its long foot).

:func:`place_target` then moves it next to the robot (the default placement is the one
the morph uses unless told otherwise; see ``docs/morphing.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..tolerances import TOL

__all__ = [
    "BUILTIN_TARGETS",
    "MIN_TARGET_POINTS",
    "builtin_mesh",
    "check_target_points",
    "load_target",
    "mesh_area_centroid",
    "place_target",
    "sample_surface",
]

#: Fewer points than this cannot describe a 3-D shape (nor give a principal-axes frame).
MIN_TARGET_POINTS = 4
#: Points sampled from a mesh target when the caller does not say.
DEFAULT_TARGET_POINTS = 2000
BUILTIN_TARGETS = ("cube", "l-shape")

_POINT_SUFFIXES = {".npy", ".xyz", ".txt", ".csv", ".pts"}
_MESH_SUFFIXES = {".stl", ".obj", ".ply", ".off", ".glb", ".gltf"}


def _box_faces() -> np.ndarray:
    """Triangles of the box whose corner ``4x + 2y + z`` sits at ``(x, y, z) in {0, 1}^3``."""
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.asarray([(a, b, c) for a, b, c, _ in quads] + [(a, c, d) for a, _, c, d in quads], dtype=np.int64)


def builtin_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(v, 3)`` and faces ``(f, 3)`` of a built-in target, before placement.

    ``cube``: the unit cube ``[0, 1]^3``. ``l-shape``: the L profile
    ``(0,0) (2,0) (2,1) (1,1) (1,2) (0,2)`` in the x-z plane extruded over ``y in [0, 1]``
    (a foot 2 long and a tower 2 high, both 1 thick).
    """
    if name == "cube":
        corners = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], dtype=np.float64)
        return corners, _box_faces()
    if name == "l-shape":
        profile = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=np.float64)  # (x, z)
        p = len(profile)
        front = np.column_stack([profile[:, 0], np.zeros(p), profile[:, 1]])
        back = front + np.array([0.0, 1.0, 0.0])
        verts = np.vstack([front, back])
        # caps: the L as a fan of the convex pieces (0,1,2,3 + 0,3,4,5), both triangulated
        cap = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]], dtype=np.int64)
        side = [[i, (i + 1) % p, (i + 1) % p + p] for i in range(p)] + [[i, (i + 1) % p + p, i + p] for i in range(p)]
        # outward normals: the front cap (y = 0) faces -y, the back +y, the walls away
        faces = np.vstack([cap, cap[:, ::-1] + p, np.asarray(side, dtype=np.int64)[:, ::-1]])
        return verts, faces
    raise InputError(f"target {name!r}: unknown built-in (expected one of {', '.join(BUILTIN_TARGETS)} or a file)")


def _face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator, *, where: str = "mesh"
) -> np.ndarray:
    """Points distributed uniformly over a triangle mesh's surface.

    Faces are drawn with probability proportional to area (zero-area faces are never drawn),
    then a point uniform in the triangle by the square-root rule.

    Parameters
    ----------
    vertices : ndarray, shape (v, 3)
    faces : ndarray, shape (f, 3), int
    n : int
        Number of points.
    rng : numpy.random.Generator
    where : str
        Names the mesh in error messages.

    Returns
    -------
    points : ndarray, shape (n, 3)

    Raises
    ------
    InputError
        If the mesh has no area.
    """
    areas = _face_areas(vertices, faces)
    total = float(areas.sum())
    if not np.isfinite(total) or total <= 0.0:
        raise InputError(f"{where}: all {len(faces)} faces have zero area; nothing to sample")
    cdf = np.cumsum(areas / total)
    cdf[-1] = 1.0
    face = np.minimum(np.searchsorted(cdf, rng.random(n), side="right"), len(faces) - 1)
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    tri = vertices[faces[face]]
    w = np.column_stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2])
    return np.einsum("ij,ijk->ik", w, tri)


def mesh_area_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted centroid ``(3,)`` of a triangle mesh's surface."""
    areas = _face_areas(vertices, faces)
    centres = vertices[faces].mean(axis=1)
    return np.asarray(areas @ centres / areas.sum())


def check_target_points(points: object, where: str = "target") -> np.ndarray:
    """Validate a point cloud: shape ``(k, 3)``, finite, at least 4 points, not all coincident.

    Returns
    -------
    points : ndarray, shape (k, 3), float64 (a fresh array)

    Raises
    ------
    InputError
        Naming ``where`` and what is wrong (first bad index for non-finite values).
    """
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: expected an array of 3-D points ({exc})") from None
    if arr.size == 0:
        raise InputError(f"{where}: holds no points")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{where}: expected points of shape (k, 3), got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, c = bad[0]
        raise InputError(f"{where}: point {i} coordinate {'xyz'[c]} is not finite ({arr[i, c]})")
    big = np.argwhere(np.abs(arr) > TOL.max_coordinate)
    if big.size:
        i, c = big[0]
        raise InputError(f"{where}: point {i} coordinate {'xyz'[c]} = {arr[i, c]:g} exceeds {TOL.max_coordinate:g} m")
    if len(arr) < MIN_TARGET_POINTS:
        raise InputError(f"{where}: {len(arr)} points; a target needs at least {MIN_TARGET_POINTS}")
    if float(np.ptp(arr, axis=0).max()) <= 0.0:
        raise InputError(f"{where}: all {len(arr)} points coincide; a target needs extent")
    return arr


def _read_text_points(path: Path, delimiter: str | None) -> np.ndarray:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text point file (undecodable bytes)") from None
    rows: list[list[float]] = []
    header_seen = False
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = s.split(delimiter) if delimiter else s.split()
        if len(fields) < 3:
            raise InputError(f"{path}:{lineno}: expected at least 3 columns (x y z), got {len(fields)}")
        try:
            rows.append([float(f) for f in fields[:3]])
        except ValueError:
            if not rows and not header_seen:  # one header line before the data is allowed
                header_seen = True
                continue
            raise InputError(f"{path}:{lineno}: non-numeric value in {s[:60]!r}") from None
    return np.asarray(rows, dtype=np.float64).reshape(-1, 3)


def _load_mesh_or_cloud(path: Path, n_points: int, rng: np.random.Generator) -> np.ndarray:
    import trimesh

    try:
        obj = trimesh.load(str(path), force=None, process=False)
    except Exception as exc:  # trimesh raises many types for a corrupt file; name the file
        raise InputError(f"{path}: cannot read as a mesh or point cloud ({type(exc).__name__}: {exc})") from None
    if isinstance(obj, trimesh.Scene):
        geoms = list(obj.geometry.values())
        meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if meshes:
            obj = trimesh.util.concatenate(meshes)
        elif geoms and isinstance(geoms[0], trimesh.PointCloud):
            obj = geoms[0]
        else:
            raise InputError(f"{path}: holds no mesh faces and no points")
    if isinstance(obj, trimesh.PointCloud):
        return np.asarray(obj.vertices, dtype=np.float64)
    if not isinstance(obj, trimesh.Trimesh):
        raise InputError(f"{path}: unsupported content ({type(obj).__name__})")
    vertices = np.asarray(obj.vertices, dtype=np.float64)
    faces = np.asarray(obj.faces, dtype=np.int64)
    if len(faces) == 0:
        return vertices  # a PLY of vertices only: a point cloud
    bad = np.argwhere(~np.isfinite(vertices))
    if bad.size:
        i, c = bad[0]
        raise InputError(f"{path}: vertex {i} coordinate {'xyz'[c]} is not finite ({vertices[i, c]})")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"{path}: a face refers to a vertex that does not exist")
    return sample_surface(vertices, faces, n_points, rng, where=str(path))


def load_target(spec: str | Path, *, n_points: int = DEFAULT_TARGET_POINTS, seed: int = 0) -> np.ndarray:
    """Target points from a built-in name or a file, before placement.

    Parameters
    ----------
    spec : str or Path
        ``"cube"``, ``"l-shape"``, or the path of a point-cloud or mesh file.
    n_points : int
        Points sampled from a mesh (built-ins included); a point-cloud file keeps its own.
    seed : int
        Seed of the surface sampling.

    Returns
    -------
    points : ndarray, shape (k, 3), metres

    Raises
    ------
    InputError
        Unknown name, missing, unreadable, empty or corrupt file, non-finite values,
        too few points, a mesh with no area.
    """
    if not isinstance(n_points, (int, np.integer)) or n_points < MIN_TARGET_POINTS:
        raise InputError(f"target points: expected an integer >= {MIN_TARGET_POINTS}, got {n_points!r}")
    rng = np.random.default_rng(seed)
    name = str(spec)
    if name in BUILTIN_TARGETS:
        vertices, faces = builtin_mesh(name)
        return check_target_points(sample_surface(vertices, faces, int(n_points), rng, where=name), name)
    path = Path(spec)
    if not path.exists():
        raise InputError(f"target {name!r}: no such file, and not a built-in ({', '.join(BUILTIN_TARGETS)})")
    if not path.is_file():
        raise InputError(f"{path}: is not a file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            try:
                raw = np.load(path, allow_pickle=False)
            except ValueError as exc:
                raise InputError(f"{path}: not a numeric .npy array ({exc})") from None
            pts = np.asarray(raw)
            if pts.dtype.kind not in "iuf":
                raise InputError(f"{path}: expected a numeric array, got dtype {pts.dtype}")
        elif suffix == ".csv":
            pts = _read_text_points(path, ",")
        elif suffix in _POINT_SUFFIXES:
            pts = _read_text_points(path, None)
        elif suffix in _MESH_SUFFIXES:
            pts = _load_mesh_or_cloud(path, int(n_points), rng)
        else:
            raise InputError(
                f"{path}: unknown target format {suffix or '(no suffix)'!r} "
                f"(point clouds: .npy .xyz .txt .csv .ply; meshes: .stl .obj .ply .off)"
            )
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return check_target_points(pts, str(path))


def place_target(
    points: np.ndarray,
    robot_positions: np.ndarray,
    *,
    scale: float = 1.0,
    centre: np.ndarray | None = None,
    on_ground: bool = True,
) -> np.ndarray:
    """The default ("paper") placement of a target next to the robot.

    The target is scaled uniformly so that its bounding-box diagonal equals the robot's
    (times ``scale``), centred on the robot's centroid in x and y (or on ``centre``), and
    lifted or lowered so that its lowest point rests on the ground ``z = 0``. Its
    orientation is kept as given.

    Parameters
    ----------
    points : ndarray, shape (k, 3)
        Target points as loaded.
    robot_positions : ndarray, shape (n, 3)
        The robot's initial configuration.
    scale : float
        Multiplies the size chosen above; 1 matches the robot's bounding size.
    centre : ndarray, shape (3,) or (2,), optional
        Where the target's centroid goes (x, y; and z when ``on_ground`` is False).
    on_ground : bool
        Rest the target on ``z = 0``; otherwise centre it in z too.

    Returns
    -------
    placed : ndarray, shape (k, 3)
    """
    if not (isinstance(scale, (int, float, np.floating)) and np.isfinite(scale) and scale > 0):
        raise InputError(f"--scale: must be a positive number, got {scale!r}")
    q = np.asarray(points, dtype=np.float64)
    rob = np.asarray(robot_positions, dtype=np.float64)
    size_robot = float(np.linalg.norm(np.ptp(rob, axis=0)))
    size_target = float(np.linalg.norm(np.ptp(q, axis=0)))
    s = scale * size_robot / size_target
    q = (q - q.mean(axis=0)) * s
    if centre is None:
        target_c = rob.mean(axis=0)
    else:
        c = np.asarray(centre, dtype=np.float64).reshape(-1)
        if c.shape not in ((2,), (3,)) or not np.all(np.isfinite(c)):
            raise InputError(f"target centre: expected 2 or 3 finite numbers, got {centre!r}")
        target_c = np.array([c[0], c[1], c[2] if len(c) == 3 else rob.mean(axis=0)[2]])
    q = q + target_c
    if on_ground:
        q[:, 2] -= q[:, 2].min()
    return q
