r"""A neck pinched shut splits its bubble (``effects.film_contact.neck = "split"``).

The event
---------
Far above threshold a vertex v of bubble B can be driven onto a film g of B that is not one
corner away (:mod:`vertex.film_contact` reconnects those): B is pinched at a neck between v and
g, with a lobe of B on one side of the neck and B's body on the other. (The squeezed-triangle
case: hexagon 66 is pinched by its vertex 155 against its film 212 at 1.5e-5 sqrt(A); the lobe
is the sliver between its films 214 and 210 + 212, angle 2.5 degrees at vertex 134, 0.03 A.)

In a 2D foam the two facing films of the neck (g, B|R, and v's film f along the lobe, B|P) meet:
the four-fold point (R, lobe, P, body) dissociates with the pair at the smaller angle together
(g's lobe part and f's lobe part enclosing the lobe), so a P|R film forms across the neck: the
T1 between the two facing films. The lobe and the body no longer share a film or a vertex:
they are two bubbles. Bubble break-up of this kind is what flowing foams do at a constriction
at high capillary number; the paper's model (no change of the number of bubbles) has no move
for it.

The construction
----------------
X is v's foot on g. The new film n (P|R) lies on g, centred on X, of length 2 s with
s = ``half_length`` (epsilon' by default, the length the paper gives a T1's new film), both
ends Z_lobe and Z_body on g (at most 0.4 of the way to g's ends). f is cut at v: its lobe part
now starts at Z_lobe, and a new film v-Z_body (P|body) joins v to the neck. g's two parts
bound the lobe and the body. V + 2, E + 3, F + 1: V - E + F stays 0; every vertex is trivalent;
no vertex moved. Areas: R's is exact (Z on g); P gains the thin triangle between f and its
moved lobe part (about s |f| sin(angle) / 2) and the gap triangle, from the lobe and the body;
``area_moved`` records the largest change. The gas of B is shared in proportion to the areas of
its two parts (each part keeps B's pressure): the total reference area is conserved.

f is the film of v at the smaller angle to g (the one the lobe lies along); when that split
would break the network (crossing films, a non-positive area) the other is tried, then the
split is refused, nothing changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh
from .step_guard import network_problem

__all__ = ["SplitRecord", "split_neck"]


@dataclass
class SplitRecord:
    """Outcome of one :func:`split_neck`.

    Attributes
    ----------
    bubble : int
        B, the pinched bubble (it keeps its id for the larger part).
    new_bubble : int
        The id of the other part (F before the split), -1 when refused.
    area_moved : float
        The largest change of one bubble's area [sqrt(A)^2] (the parts counted against B).
    lobe_area : float
        The smaller part's area [sqrt(A)^2].
    refused : bool
    reason : str
    """

    bubble: int
    new_bubble: int = -1
    area_moved: float = 0.0
    lobe_area: float = 0.0
    refused: bool = False
    reason: str = ""


def _half_vector(mesh: Mesh, h: int) -> np.ndarray:
    e, s = h >> 1, h & 1
    tail, head = mesh.edge_vertices[e, s], mesh.edge_vertices[e, 1 - s]
    sign = 1 - 2 * s
    return mesh.positions[head] + sign * mesh.edge_shift[e] * mesh.box - mesh.positions[tail]


def _cycle(mesh: Mesh, start: int) -> list[int]:
    out, h = [], start
    while True:
        out.append(h)
        h = int(mesh.half_edge_next[h])
        if h == start:
            return out


def _areas(mesh: Mesh) -> np.ndarray:
    from .geometry import face_areas

    return face_areas(mesh)


def split_neck(
    mesh: Mesh, vertex_half: int, side_half: int, half_length: float, distance: float
) -> tuple[Mesh | None, SplitRecord]:
    """Split bubble B at the neck of v (tail of ``vertex_half``, which leaves v along B) and
    its side ``side_half`` (module docstring). ``half_length`` is s [sqrt(A)]; a neck whose
    films leave less than ``distance`` [sqrt(A)] for s is refused. Returns the new mesh (or
    None when refused) and the record; ``mesh`` is never changed."""
    bubble = int(mesh.half_edge_face[side_half])
    record = SplitRecord(bubble)
    if bubble == mesh.large_bubble:
        record.refused, record.reason = True, "the LB is not split (it is the measured bubble)"
        return None, record
    cycle = _cycle(mesh, int(vertex_half))
    if int(side_half) not in cycle:
        record.refused, record.reason = True, "the film is not a side of the vertex's bubble"
        return None, record
    k = cycle.index(int(side_half))
    if k < 2 or k > len(cycle) - 2:
        record.refused, record.reason = True, "a corner pair, not a neck"
        return None, record
    # B unwrapped in v's frame: point[i] is the tail of cycle[i].
    points = np.zeros((len(cycle) + 1, 2))
    points[0] = mesh.positions[mesh.edge_vertices[vertex_half >> 1, vertex_half & 1]]
    for i, h in enumerate(cycle):
        points[i + 1] = points[i] + _half_vector(mesh, h)
    v = points[0]
    tail, head = points[k], points[k + 1]
    along = head - tail
    t = float(np.clip(np.dot(v - tail, along) / np.dot(along, along), 0.0, 1.0))
    foot = tail + t * along
    length = float(np.hypot(*along))
    s = min(half_length, 0.4 * t * length, 0.4 * (1.0 - t) * length)
    if s < distance:
        record.refused = True
        record.reason = f"the neck lies within {distance:g} of an end of film {side_half >> 1}"
        return None, record
    unit = along / length

    def angle(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.arccos(np.clip(np.dot(a, b) / np.hypot(*a) / np.hypot(*b), -1, 1)))

    # f = vertex_half (the lobe is the chain before g) or its predecessor (the chain after g).
    forward = angle(points[1] - v, tail - foot)
    backward = angle(points[-2] - v, head - foot)
    tried = []
    for lobe_first in (True, False) if forward <= backward else (False, True):
        work = _split(mesh, cycle, k, points, foot, unit, s, lobe_first)
        problem = network_problem(work)
        if problem is None:
            return work, _finish(mesh, work, record)
        tried.append(problem.message)
    record.refused = True
    record.reason = "the split would break the network: " + "; ".join(tried)
    return None, record


def _finish(mesh: Mesh, work: Mesh, record: SplitRecord) -> SplitRecord:
    before, after = _areas(mesh), _areas(work)
    b, n = record.bubble, mesh.n_bubbles
    whole = after[b] + after[n]
    if after[n] > after[b]:  # the larger part keeps B's id
        for name in ("half_edge_face",):
            faces = getattr(work, name)
            lobe, body = faces == n, faces == b
            faces[lobe], faces[body] = b, n
        after = _areas(work)
    share = mesh.target_area[b] / whole
    work.target_area[b] = share * after[b]
    work.target_area[n] = share * after[n]
    change = after[:n] - before
    change[b] = after[b] + after[n] - before[b]
    record.new_bubble = n
    record.area_moved = float(np.max(np.abs(change)))
    record.lobe_area = float(after[n])
    return record


def _split(
    mesh: Mesh,
    cycle: list[int],
    k: int,
    points: np.ndarray,
    foot: np.ndarray,
    unit: np.ndarray,
    s: float,
    lobe_first: bool,
) -> Mesh:
    """The split on a copy. ``lobe_first``: f is cycle[0] (leaving v) and the lobe is
    cycle[0..k-1]; else f is cycle[-1] (arriving at v) and the lobe is cycle[k+1..]."""
    V, E, F = mesh.n_vertices, mesh.n_edges, mesh.n_bubbles
    nxt = mesh.half_edge_next
    face = mesh.half_edge_face
    v = int(mesh.edge_vertices[cycle[0] >> 1, cycle[0] & 1])
    g = cycle[k]
    z_lobe, z_body = V, V + 1
    # Z_lobe toward g's end on the lobe side.
    toward_tail = foot - s * unit
    toward_head = foot + s * unit
    lobe_point, body_point = (
        (toward_tail, toward_head) if lobe_first else (toward_head, toward_tail)
    )
    positions = np.vstack([mesh.positions, lobe_point, body_point])
    # Unwrapped (v-frame) point of every vertex we touch, for the edge shifts.
    where = {v: points[0], z_lobe: lobe_point, z_body: body_point}
    for i, h in enumerate(cycle):
        where.setdefault(int(mesh.edge_vertices[h >> 1, h & 1]), points[i])
    edge_vertices = np.vstack([mesh.edge_vertices, np.zeros((3, 2), dtype=np.int64)])
    edge_shift = np.vstack([mesh.edge_shift, np.zeros((3, 2), dtype=np.int64)])
    half_face = np.concatenate([face, np.zeros(6, dtype=np.int64)])
    half_next = np.concatenate([nxt, np.zeros(6, dtype=np.int64)])
    e_body, e_n, e_g2 = E, E + 1, E + 2
    hb, hn, hg2 = 2 * e_body, 2 * e_n, 2 * e_g2  # their forward halves (tail -> head)

    def prev(h: int) -> int:
        p = int(nxt[h])
        while int(nxt[p]) != h:
            p = int(nxt[p])
        return p

    def set_end(h: int, end: int, vertex: int) -> None:
        """Half-edge ``h``'s tail (end 0) or head (end 1) becomes ``vertex``."""
        edge_vertices[h >> 1, (h & 1) ^ end] = vertex

    def set_edge(e: int, tail_vertex: int, head_vertex: int) -> None:
        edge_vertices[e] = (tail_vertex, head_vertex)

    bubble = int(face[g])
    if lobe_first:
        f = cycle[0]  # v -> p1 becomes Z_lobe -> p1
        r_in = prev(g ^ 1)
        p_out = int(nxt[f ^ 1])
        g_out = int(nxt[g])
        set_end(f, 0, z_lobe)
        set_end(g, 1, z_lobe)  # g: T -> Z_lobe
        set_edge(e_body, v, z_body)  # hb: v -> Z_body, body on its left
        set_edge(e_n, z_lobe, z_body)  # hn: Z_lobe -> Z_body, P on its left
        set_edge(e_g2, z_body, int(mesh.edge_vertices[g >> 1, 1 - (g & 1)]))  # Z_body -> H
        last = cycle[-1]
        half_next[g] = f  # lobe: f, ..., g
        half_next[last] = hb  # body: ..., last, hb, hg2, g_out, ...
        half_next[hb] = hg2
        half_next[hg2] = g_out
        half_next[f ^ 1] = hn  # P: ..., p1 -> Z_lobe, hn, twin(hb), p_out
        half_next[hn] = hb ^ 1
        half_next[hb ^ 1] = p_out
        half_next[r_in] = hg2 ^ 1  # R: ..., H -> Z_body, Z_body -> Z_lobe, twin(g) ...
        half_next[hg2 ^ 1] = hn ^ 1
        half_next[hn ^ 1] = g ^ 1
        lobe = cycle[: k + 1]
        body = [*cycle[k + 1 :], hb, hg2]
        p_face, r_face = int(face[f ^ 1]), int(face[g ^ 1])
        half_face[[hn, hb ^ 1]] = p_face
        half_face[[hn ^ 1, hg2 ^ 1]] = r_face
    else:
        f = cycle[-1]  # q: r -> v becomes r -> Z_lobe
        r_in = prev(g ^ 1)
        p_in = prev(f ^ 1)  # the P half arriving at v before twin(f)
        g_out = int(nxt[g])
        set_end(f, 1, z_lobe)
        set_end(g, 1, z_body)  # g: T -> Z_body
        set_edge(e_body, z_body, v)  # hb: Z_body -> v, body on its left
        set_edge(e_n, z_body, z_lobe)  # hn: Z_body -> Z_lobe, P on its left
        set_edge(e_g2, z_lobe, int(mesh.edge_vertices[g >> 1, 1 - (g & 1)]))  # Z_lobe -> H
        half_next[f] = hg2  # lobe: hg2, g_out, ..., f
        half_next[hg2] = g_out
        half_next[g] = hb  # body: g, hb, cycle[0], ...
        half_next[hb] = cycle[0]
        half_next[p_in] = hb ^ 1  # P: ..., v -> Z_body, hn, twin(f) (Z_lobe -> r)
        half_next[hb ^ 1] = hn
        half_next[hn] = f ^ 1
        half_next[r_in] = hg2 ^ 1  # R: ..., H -> Z_lobe, Z_lobe -> Z_body, twin(g) ...
        half_next[hg2 ^ 1] = hn ^ 1
        half_next[hn ^ 1] = g ^ 1
        lobe = [hg2, *cycle[k + 1 :]]
        body = [*cycle[: k + 1], hb]
        p_face, r_face = int(face[f ^ 1]), int(face[g ^ 1])
        half_face[[hn, hb ^ 1]] = p_face
        half_face[[hn ^ 1, hg2 ^ 1]] = r_face
    half_face[lobe] = F
    half_face[body] = bubble
    # Shifts of every edge with a moved or new end, from the v-frame points.
    for e in {f >> 1, g >> 1, e_body, e_n, e_g2}:
        a, b = (int(x) for x in edge_vertices[e])
        if a not in where or b not in where:
            raise AssertionError(f"edge {e}: an end outside the walked bubble")
        gap = where[b] - where[a] - (positions[b] - positions[a])
        edge_shift[e] = np.rint(gap / mesh.box).astype(np.int64)
    return Mesh(
        mesh.box.copy(),
        positions,
        edge_vertices,
        edge_shift,
        half_face,
        half_next,
        np.concatenate([mesh.target_area, [0.0]]),
        mesh.large_bubble,
    )
