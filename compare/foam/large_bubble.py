"""The large bubble (LB): merge neighbouring small bubbles, or inflate one bubble's target area.

Merging removes the films between the chosen bubbles and then the vertices left with two
films, joining each such pair of edges into one straight edge between the remaining trivalent
vertices (their image offsets add). Inflating is the paper's way: one bubble's reference area
is set to ``area_ratio`` times the mean, and the model grows it, with T1s, as it relaxes.
"""

from __future__ import annotations

import numpy as np
from matplotlib.path import Path

from .checks import network_invariants
from .network import FoamNetwork

__all__ = ["bubble_containing", "inflate_large_bubble", "merge_large_bubble", "periodic_distance"]


def _check_inputs(net: FoamNetwork, area_ratio: float, position) -> np.ndarray:
    point = np.asarray(position, dtype=float)
    if point.shape != (2,) or not np.all((point >= 0.0) & (point < 1.0)):
        raise ValueError(
            f"position = {position!r} is not allowed: expected two fractions of the box "
            "(x, y), each in [0, 1)"
        )
    if not area_ratio >= 1.0:
        raise ValueError(f"area_ratio = {area_ratio!r} is not allowed: expected >= 1")
    if net.large_bubble >= 0:
        raise ValueError(
            f"the network already has a large bubble (index {net.large_bubble}); build a new one"
        )
    return point * net.box


def periodic_distance(points: np.ndarray, point: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Distance from each of ``points`` (shape (n, 2)) to ``point`` on the torus, shape (n,)."""
    delta = points - point
    delta -= np.rint(delta / box) * box
    return np.hypot(delta[:, 0], delta[:, 1])


def bubble_containing(net: FoamNetwork, point: np.ndarray) -> int:
    """Index of the bubble whose polygon (in any periodic image) contains ``point`` [sqrt(A)].

    Bubbles are tried in order of centroid distance; a point exactly on a film falls back to
    the bubble with the nearest centroid.
    """
    point = np.asarray(point, dtype=float)
    polygons = net.bubble_polygons()
    order = np.argsort(periodic_distance(net.centroids(), point, net.box), kind="stable")
    for k in order:
        poly = polygons[k]
        lo = np.ceil((poly.min(axis=0) - point) / net.box).astype(int)
        hi = np.floor((poly.max(axis=0) - point) / net.box).astype(int)
        path = Path(poly)
        for ix in range(lo[0], hi[0] + 1):
            for iy in range(lo[1], hi[1] + 1):
                if path.contains_point(point + np.array([ix, iy]) * net.box):
                    return int(k)
    return int(order[0])


def _grow_cluster(
    net: FoamNetwork, point: np.ndarray, size: int, forced: set[int] = frozenset()
) -> list[int]:
    """Bubbles of a compact connected cluster grown from the one containing ``point``.

    Bubbles in ``forced`` are taken as soon as they touch the cluster.
    """
    distance = periodic_distance(net.centroids(), point, net.box)
    neighbours = [set() for _ in range(net.n_bubbles)]
    for a, b in net.bubble_neighbours():
        if a != b:
            neighbours[a].add(int(b))
            neighbours[b].add(int(a))
    cluster = [bubble_containing(net, point)]
    members = set(cluster)
    frontier = set(neighbours[cluster[0]])
    while len(cluster) < size:
        # Nearest to the point first; the index breaks exact ties reproducibly.
        nearest = min(frontier, key=lambda k: (k not in forced, distance[k], k))
        cluster.append(nearest)
        members.add(nearest)
        frontier |= neighbours[nearest]
        frontier -= members
    return cluster


def _corners_left(net: FoamNetwork, cluster: list[int]) -> np.ndarray:
    """Number of trivalent corners each bubble keeps once ``cluster`` is merged, shape (F,).

    A corner of an outside bubble disappears when the two other bubbles at that vertex are both
    merged. A bubble left with fewer than three corners would become a flat 2-gon (or, when it
    is enclosed by the cluster, vanish into a hole): such bubbles must be merged too.
    """
    in_cluster = np.zeros(net.n_bubbles, dtype=bool)
    in_cluster[cluster] = True
    tails = net.half_edge_tail()
    merged_at_vertex = np.bincount(
        tails, weights=in_cluster[net.half_edge_face], minlength=net.n_vertices
    )
    kept = ~in_cluster[net.half_edge_face] & (merged_at_vertex[tails] != 2)
    return np.bincount(net.half_edge_face, weights=kept, minlength=net.n_bubbles)


def _valid_cluster(net: FoamNetwork, point: np.ndarray, size: int) -> tuple[list[int], list[int]]:
    """A cluster of ``size`` bubbles leaving every outside bubble at least three corners."""
    forced: set[int] = set()
    for _ in range(size + 1):
        cluster = _grow_cluster(net, point, size, forced)
        outside = np.ones(net.n_bubbles, dtype=bool)
        outside[cluster] = False
        starved = set(np.flatnonzero(outside & (_corners_left(net, cluster) < 3)).tolist())
        if not starved:
            return cluster, sorted(forced)
        if starved <= forced:
            break
        forced |= starved
    raise ValueError(
        f"no compact cluster of {size} bubbles around the point leaves every outside bubble "
        "with three corners or more (it would enclose bubbles or wrap around the box): choose "
        "another large_bubble.area_ratio or position"
    )


def merge_large_bubble(
    net: FoamNetwork, area_ratio: float, position: tuple[float, float]
) -> FoamNetwork:
    """Merge the ``round(area_ratio)`` bubbles nearest a point into one large bubble.

    The cluster starts with the bubble containing the point and grows by the neighbouring bubble
    whose centroid is nearest the point (periodic distance), so it is compact and connected. An
    outside bubble that would keep fewer than three corners (a future 2-gon, or a bubble the
    cluster encloses) is taken into the cluster as soon as it touches it and the growth is
    redone, so the count stays ``round(area_ratio)``; ``meta`` lists such "forced" bubbles.
    The films inside it are removed, then every vertex left with two films is removed and its
    two edges joined (image offsets summed), so the result is trivalent again.

    Parameters
    ----------
    net : FoamNetwork
        A valid network without a large bubble.
    area_ratio : float
        Number of small bubbles to merge (rounded), >= 1.
    position : (float, float)
        The point, as fractions of the box (x, y) in [0, 1).

    Returns
    -------
    FoamNetwork
        A new network; the LB takes the place of the cluster's first bubble in the bubble
        order, has ``target_area`` the sum of the merged ones, and ``large_bubble`` is its index.
        ``meta["large_bubble"]`` records the method, the merged bubbles (old indices), the map
        from old to new bubble indices (-1 for merged ones other than the first) and the LB's
        number of sides.

    Raises
    ------
    ValueError
        If the merged region is not a disc (it encloses small bubbles or wraps around the box).
    """
    point = _check_inputs(net, area_ratio, position)
    size = int(round(area_ratio))
    if size > net.n_bubbles - 1:
        raise ValueError(
            f"area_ratio = {area_ratio!r} is not allowed: it would merge {size} of the "
            f"{net.n_bubbles} bubbles; at most {net.n_bubbles - 1} can be merged"
        )
    cluster, forced = _valid_cluster(net, point, size)
    merged = _merge_faces(net, np.array(cluster))
    problems = network_invariants(
        merged.box,
        merged.positions,
        merged.edge_vertices,
        merged.edge_shift,
        merged.half_edge_face,
        merged.half_edge_next,
        merged.n_bubbles,
    )
    if problems:
        raise ValueError(
            f"merging {size} bubbles around position {tuple(position)} does not give a valid "
            "large bubble (it encloses small bubbles or wraps around the box?): "
            + "; ".join(problems)
        )
    merged.meta["large_bubble"] = {
        "method": "merge",
        "area_ratio": float(area_ratio),
        "position": [float(p) for p in position],
        "merged_bubbles": [int(k) for k in cluster],
        "forced_bubbles": forced,
        "bubble_index_map": merged.meta.pop("_bubble_index_map"),
        "sides": int(merged.sides()[merged.large_bubble]),
        "removed_vertices": net.n_vertices - merged.n_vertices,
        "straightened_vertices": merged.meta.pop("_straightened_vertices"),
        "merged_area": float(np.sum(net.areas()[cluster])),
        "initial_area": float(merged.areas()[merged.large_bubble]),
        "target_area": float(merged.target_area[merged.large_bubble]),
    }
    return merged


def _merge_faces(net: FoamNetwork, cluster: np.ndarray) -> FoamNetwork:
    """Remove the films between the bubbles of ``cluster`` and the vertices left with two."""
    face, nxt = net.half_edge_face, net.half_edge_next
    in_cluster = np.zeros(net.n_bubbles, dtype=bool)
    in_cluster[cluster] = True
    removed = np.repeat(in_cluster[face[0::2]] & in_cluster[face[1::2]], 2)

    keep_face = ~in_cluster
    keep_face[cluster[0]] = True
    new_face = np.cumsum(keep_face) - 1
    new_face[in_cluster] = new_face[cluster[0]]

    # Around the merged bubble, skip removed films by turning around their common vertex.
    merged_next = nxt.copy()
    for h in np.flatnonzero(~removed):
        following = nxt[h]
        while removed[following]:
            following = nxt[following ^ 1]
        merged_next[h] = following

    tails = net.half_edge_tail()
    kept = np.flatnonzero(~removed)
    degree = np.bincount(tails[kept], minlength=net.n_vertices)
    if np.any((degree == 1) | (degree > 3)):
        raise ValueError(
            "merging left a vertex of degree 1 or above 3: the input network is not valid"
        )
    shift = np.empty((2 * net.n_edges, 2), dtype=np.int64)
    shift[0::2], shift[1::2] = net.edge_shift, -net.edge_shift
    heads = net.edge_vertices.ravel()[np.arange(2 * net.n_edges) ^ 1]

    # A chain runs from a trivalent vertex through degree-2 vertices to the next trivalent one.
    chain_last, chain_shift, chain_of_start = {}, {}, {}
    covered = 0
    for h in kept:
        if degree[tails[h]] != 3:
            continue
        total, last = shift[h].copy(), h
        covered += 1
        while degree[heads[last]] == 2:
            last = merged_next[last]
            total += shift[last]
            covered += 1
        chain_last[h], chain_shift[h] = last, total
    if covered != kept.size:
        raise ValueError("merging left a closed loop of films with no trivalent vertex")
    # Each chain and its reverse (starting at the twin of its last half-edge) form one edge.
    n_edges = 0
    for h in sorted(chain_last):
        if h in chain_of_start:
            continue
        chain_of_start[h] = 2 * n_edges
        chain_of_start[chain_last[h] ^ 1] = 2 * n_edges + 1
        n_edges += 1

    vertex_kept = degree == 3
    new_vertex = np.cumsum(vertex_kept) - 1
    edge_vertices = np.empty((n_edges, 2), dtype=np.int64)
    edge_shift = np.empty((n_edges, 2), dtype=np.int64)
    half_edge_face = np.empty(2 * n_edges, dtype=np.int64)
    half_edge_next = np.empty(2 * n_edges, dtype=np.int64)
    for h, new_half in chain_of_start.items():
        if new_half % 2 == 0:
            edge = new_half // 2
            edge_vertices[edge] = new_vertex[[tails[h], heads[chain_last[h]]]]
            edge_shift[edge] = chain_shift[h]
        half_edge_face[new_half] = new_face[face[h]]
        half_edge_next[new_half] = chain_of_start[merged_next[chain_last[h]]]

    target_area = np.zeros(int(keep_face.sum()))
    np.add.at(target_area, new_face, net.target_area)
    index_map = np.where(keep_face, new_face, -1)
    meta = dict(net.meta)
    meta["_bubble_index_map"] = index_map.tolist()
    meta["_straightened_vertices"] = int(np.sum(degree == 2))
    return FoamNetwork(
        box=net.box.copy(),
        positions=net.positions[vertex_kept].copy(),
        edge_vertices=edge_vertices,
        edge_shift=edge_shift,
        half_edge_face=half_edge_face,
        half_edge_next=half_edge_next,
        target_area=target_area,
        large_bubble=int(new_face[cluster[0]]),
        seed=net.seed,
        meta=meta,
    )


def inflate_large_bubble(
    net: FoamNetwork, area_ratio: float, position: tuple[float, float]
) -> FoamNetwork:
    """Make the bubble nearest a point the LB by raising its target area (the paper's way).

    Only ``target_area`` changes: the bubble's target becomes ``area_ratio`` times the mean
    target area of the network as given; the model then grows it (with T1s) while relaxing.

    Parameters
    ----------
    net : FoamNetwork
        A network without a large bubble.
    area_ratio : float
        LB target area in units of the mean small-bubble target area, >= 1.
    position : (float, float)
        The point, as fractions of the box (x, y) in [0, 1); the bubble whose centroid is
        nearest it (periodic distance) is chosen.

    Returns
    -------
    FoamNetwork
        A copy with ``large_bubble`` set and ``meta["large_bubble"]`` recording the choice.
    """
    point = _check_inputs(net, area_ratio, position)
    distance = periodic_distance(net.centroids(), point, net.box)
    chosen = int(np.argmin(distance))
    target_area = net.target_area.copy()
    target_area[chosen] = area_ratio * float(np.mean(net.target_area))
    meta = dict(net.meta)
    meta["large_bubble"] = {
        "method": "inflate",
        "area_ratio": float(area_ratio),
        "position": [float(p) for p in position],
        "bubble": chosen,
        "target_area": float(target_area[chosen]),
        "initial_area": float(net.areas()[chosen]),
    }
    return FoamNetwork(
        box=net.box.copy(),
        positions=net.positions.copy(),
        edge_vertices=net.edge_vertices.copy(),
        edge_shift=net.edge_shift.copy(),
        half_edge_face=net.half_edge_face.copy(),
        half_edge_next=net.half_edge_next.copy(),
        target_area=target_area,
        large_bubble=chosen,
        seed=net.seed,
        meta=meta,
    )
