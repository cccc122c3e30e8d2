"""Lighter visual meshes for the Stretch, made at build time by vertex clustering.

The URDF's visual STLs hold 230k triangles; the CPU rasterizer (Mesa llvmpipe
under EGL) spends most of a frame on them. Snapping vertices to a small grid
and dropping the triangles that collapse keeps the silhouette at the cameras'
resolution while cutting the count about tenfold. Deterministic and fast
(milliseconds), so there is nothing to cache.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_STL_TRIANGLE = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def read_binary_stl(path: Path) -> np.ndarray:
    """Triangles of a binary STL as an (n, 3, 3) float array (metres)."""
    raw = path.read_bytes()
    if len(raw) < 84:
        raise ValueError(f"{path}: too short to be a binary STL")
    count = int(np.frombuffer(raw, "<u4", count=1, offset=80)[0])
    if 84 + count * _STL_TRIANGLE.itemsize != len(raw):
        raise ValueError(f"{path}: not a binary STL (size does not match {count} triangles)")
    return np.frombuffer(raw, _STL_TRIANGLE, count=count, offset=84)["v"].astype(np.float64)


def cluster_decimate(triangles: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces after merging all vertices within one grid cell of size ``cell``.

    Each cell's vertex is the mean of the vertices that fell in it; faces whose corners
    merged are dropped, and so are duplicate faces.
    """
    if cell <= 0:
        raise ValueError("cell must be positive")
    corners = triangles.reshape(-1, 3)
    keys = np.floor(corners / cell).astype(np.int64)
    keys -= keys.min(axis=0)
    span = int(keys.max()) + 1
    _, cluster, counts = np.unique((keys[:, 0] * span + keys[:, 1]) * span + keys[:, 2],
                                   return_inverse=True, return_counts=True)
    cluster = cluster.reshape(-1)
    verts = np.zeros((len(counts), 3))
    np.add.at(verts, cluster, corners)
    verts /= counts[:, None]
    faces = cluster.reshape(-1, 3)
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    n = len(counts)
    ordered = np.sort(faces, axis=1)
    _, first = np.unique((ordered[:, 0] * n + ordered[:, 1]) * n + ordered[:, 2], return_index=True)
    faces = faces[np.sort(first)]
    used, faces = np.unique(faces, return_inverse=True)
    return verts[used], faces.reshape(-1, 3)


def simplified_mesh(path: Path, max_faces: int, cell: float = 0.004) -> tuple[np.ndarray, np.ndarray] | None:
    """A clustered copy of the mesh at ``path`` if it has more than ``max_faces`` faces, else None.

    The cell grows until the face budget is met.
    """
    triangles = read_binary_stl(path)
    if len(triangles) <= max_faces:
        return None
    while True:
        verts, faces = cluster_decimate(triangles, cell)
        if len(faces) <= max_faces or cell > 0.05:
            return verts, faces
        cell *= 1.5
