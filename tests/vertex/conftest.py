"""Small periodic foams for the vertex tests, built here so the tests do not depend on compare."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Voronoi, cKDTree

from vertex.mesh import Mesh

HEX_SIDE = np.sqrt(2.0 / (3.0 * np.sqrt(3.0)))  # side of a regular hexagon of area 1


def mesh_from_polygons(box: np.ndarray, polygons: list[np.ndarray], target_area=None) -> Mesh:
    """A Mesh from counter-clockwise bubble polygons given by unwrapped corner coordinates.

    Corners are identified modulo the box (within 1e-7); each polygon side becomes a half-edge,
    and the image offset of its head is read from the unwrapped coordinates.
    """
    box = np.asarray(box, dtype=float)
    corners = np.concatenate(polygons)
    wrapped = np.mod(corners, box)
    wrapped[np.isclose(wrapped, box)] = 0.0
    tree = cKDTree(wrapped, boxsize=box)
    parent = np.arange(len(corners))
    for i, j in sorted(tree.query_pairs(1e-7)):
        ri, rj = parent[i], parent[j]
        while parent[ri] != ri:
            ri = parent[ri]
        while parent[rj] != rj:
            rj = parent[rj]
        parent[max(ri, rj)] = min(ri, rj)
    roots = np.array([_root(parent, i) for i in range(len(corners))])
    unique_roots, vertex_of = np.unique(roots, return_inverse=True)
    positions = wrapped[unique_roots]
    image = np.rint((corners - positions[vertex_of]) / box).astype(np.int64)
    edges: dict[tuple, int] = {}
    edge_vertices, edge_shift, half_face, half_next = [], [], {}, {}
    offset = 0
    for face, poly in enumerate(polygons):
        n = len(poly)
        ids = vertex_of[offset : offset + n]
        imgs = image[offset : offset + n]
        halves = []
        for k in range(n):
            a, b = int(ids[k]), int(ids[(k + 1) % n])
            shift = tuple(imgs[(k + 1) % n] - imgs[k])
            back = (b, a, (-shift[0], -shift[1]))
            if back in edges:
                h = 2 * edges[back] + 1
            else:
                edges[(a, b, shift)] = len(edge_vertices)
                edge_vertices.append((a, b))
                edge_shift.append(shift)
                h = 2 * (len(edge_vertices) - 1)
            half_face[h] = face
            halves.append(h)
        for k in range(n):
            half_next[halves[k]] = halves[(k + 1) % n]
        offset += n
    n_half = 2 * len(edge_vertices)
    assert len(half_face) == n_half, "every edge must border two bubbles"
    face_arr = np.array([half_face[h] for h in range(n_half)])
    next_arr = np.array([half_next[h] for h in range(n_half)])
    if target_area is None:
        target_area = np.ones(len(polygons))
    return Mesh(box, positions, edge_vertices, edge_shift, face_arr, next_arr, target_area)


def _root(parent: np.ndarray, i: int) -> int:
    while parent[i] != i:
        i = parent[i]
    return i


def honeycomb(nx: int, ny: int, area: float = 1.0) -> Mesh:
    """Periodic honeycomb of pointy-top hexagons of the given area (ny even).

    The box is (nx w, ny 1.5 a), w = sqrt(3) a the width of a hexagon of side a.
    """
    side = HEX_SIDE * np.sqrt(area)
    width = np.sqrt(3.0) * side
    box = np.array([nx * width, ny * 1.5 * side])
    angles = np.deg2rad(30.0 + 60.0 * np.arange(6))
    corners = side * np.column_stack([np.cos(angles), np.sin(angles)])
    polygons = []
    for j in range(ny):
        for i in range(nx):
            centre = np.array([(i + 0.5 * (j % 2) + 0.5) * width, (j + 0.5) * 1.5 * side])
            polygons.append(centre + corners)
    return mesh_from_polygons(box, polygons, np.full(nx * ny, area))


def voronoi_foam(n_bubbles: int, seed: int, aspect: float = 1.0) -> Mesh:
    """Periodic Voronoi foam of ``n_bubbles`` cells of mean area 1 (one Lloyd step)."""
    rng = np.random.default_rng(seed)
    box = np.array([np.sqrt(n_bubbles * aspect), np.sqrt(n_bubbles / aspect)])
    points = rng.random((n_bubbles, 2)) * box
    for _ in range(2):
        polygons = _voronoi_polygons(points, box)
        points = np.array([np.mean(p, axis=0) for p in polygons]) % box
    polygons = _voronoi_polygons(points, box)
    return mesh_from_polygons(box, polygons, np.ones(n_bubbles))


def _voronoi_polygons(points: np.ndarray, box: np.ndarray) -> list[np.ndarray]:
    shifts = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
    order = np.argsort([abs(i) + abs(j) for i, j in shifts], kind="stable")
    tiled = np.concatenate([points + s * box for s in shifts[order]])
    diagram = Voronoi(tiled)
    polygons = []
    for k in range(len(points)):
        region = diagram.regions[diagram.point_region[k]]
        poly = diagram.vertices[region]
        angle = np.arctan2(poly[:, 1] - points[k, 1], poly[:, 0] - points[k, 0])
        polygons.append(poly[np.argsort(angle)])
    return polygons


@pytest.fixture
def hex_mesh() -> Mesh:
    return honeycomb(6, 4)


def perturbed(mesh: Mesh, amplitude: float, seed: int) -> Mesh:
    """A copy with every vertex displaced uniformly within +-amplitude (seeded)."""
    out = mesh.copy()
    rng = np.random.default_rng(seed)
    out.positions += rng.uniform(-amplitude, amplitude, out.positions.shape)
    return out
