r"""Film contact: a bubble's corner closing onto its own film (``effects.film_contact``).

The event
---------
Far above threshold the flow can close the corner of a bubble B at a vertex a: the two films of
B at a, e1 = (a, v) and e2 = (a, b), fold onto each other until v touches e2 (the "squeezed
triangle" case of ``tests/vertex/test_hard_cases.py``: hexagon 53's corner at vertex 129
closes, its 0.20-long film 207 lying on the LB's 2.37-long film 168, v = 132 at 2.5e-6 from
it). The paper's T1 acts on films shorter than epsilon only; e1 is four epsilon long here, so
no T1 comes, no step is short enough and the run stops (``vertex/step_guard.py``).

What a foam does there: the sliver of B between e1 and e2 empties, the two films zip into one
film between the bubbles beyond them (C beyond e2, D beyond e1), a disappears into it and v
becomes a four-fold junction of C|D, D|E, E|B and B|C (E the third bubble at v). A four-fold
junction dissociates; the pair of films at the smaller angle (e2 and B's other film at v) stays
together, so the new film separates C and E: B and D lose e1, C and E gain a film. That is the
T1 on e1, triggered by the corner closing instead of by e1's length.

The construction
----------------
First "at v" (:func:`_in_place` with ``at_v``): the T1's connectivity with Q at v, where the
zip of e1 onto e2 ends, and P epsilon' along e2'; a reconnection back (``BACK_ORDER``) and a
failed "at v" go on to the constructions below. Why and what it moves: :func:`_in_place`.
When a vertex v comes within ``distance`` of a film e2 of a bubble B it borders, not incident to
v, and v is B's neighbour-but-one corner of e2 (e1 = (v, a) is the side of B between them) with
e1 longer than twice that distance (B's angle at a below 30 degrees: a closed corner, not a
short film, which is the T1 rule's), the connectivity of a T1 on e1 is applied with no vertex
moved: B's new corner P (joined to e2 and to B's other film at v) is v, where it was (on e2 up
to ``distance``); the other end Q (joined to a's and v's third films) is a, where it was. The new
C|E film lies where e1 lay. This is the zip's limit before tension has straightened anything:
e2 gives up its part a..v (the sliver of B, area <= |e2| distance / 2, passes to C) and v's third
film now starts at a, so the triangle (a, v, far end of that film) passes from D to E: 0.039 A
in the squeezed-triangle case, the order of the paper's own T1, which moves 3.7 % of a bubble at
epsilon = 0.05 (vertex/t1_rule.py) and leaves the gas pressure to restore it. (Placing Q where
D and E keep their areas instead, a 2 x 2 solve since an area is linear in one vertex's
position, was tried: Q jumped 0.31 sqrt(A) there and a later event left a vertex on a film.)
If the reconnected network would break (non-positive area, crossing films), or the new film
would lie in a closed corner of its own, the zip is tried: B's wedge beyond v (between the rest
e2' of e2 and B's other film f at v) may be a sliver too, and then the facing films go on
zipping; B's new corner P slides along e2' to where that wedge is ``REOPEN`` x ``distance``
wide (:func:`_zip`; one vertex moves, B gives the triangle of f and its moved copy, 0.5 |f|
``REOPEN`` ``distance``, to the bubble beyond f, and C gains the thin triangle a, P', b, part
of B's sliver).
Then the paper's T1 on e1. If all break the network, the contact is refused and nothing
changes.

Conserved: degree 3, V - E + F = 0 (a T1's counts), the total area exactly, every vertex
position (in place; the zip moves P only), the gas of every bubble except B's sliver and the
triangle above, and the zip's two triangles (``area_moved`` records the largest change).
Lost: the line energy of the double film (one film now lies where two did: -0.20 sqrt(A) of
film in the case). Refused: B or D with three sides (it would keep two; a
closing triangle is ``effects.t2``'s), a vertex meeting a film away from its corners (a neck of
B: pinching B in two is not modelled), the four bubbles or five films not distinct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .clearance import unwrap_bubble
from .geometry import face_first_half_edges
from .mesh import Mesh
from .step_guard import _point_segment, network_problem
from .topology import apply_t1
from .topology_kernels import face_walk_kernel

__all__ = ["ContactRecord", "ContactWatch", "contact_pairs", "resolve_contact"]

# At v first (a, the zip point, moved to v: where the zip of e1 onto e2 ends), then in place
# (no vertex moves), then the zip (one vertex moves along the closed wedge), then the T1 (two
# vertices move by half of e1).
ORDER = ("at v", "in place", "zip", "T1")
# A reconnection back (the film would again separate the pair it separated before the last
# contact on it): in place first. Measured, not derived: with "at v" first there too the
# squeezed-triangle case stops at 0.681 reduced at time-step safety 0.25 (films 161 and 200).
BACK_ORDER = ("in place", "zip", "T1")
# The other corner of a film reconnected in place is open by this x distance, and the zip
# stops where B's wedge is open by this x distance.
REOPEN = 2.0
CAPACITY = 64  # contact pairs returned by one scan (there are one or two in the cases met)


@njit(cache=True)
def contact_kernel(
    edge_vectors,
    half_edge_next,
    face_first,
    distance,
    points,
    halves,
    vertex_half,
    side_half,
    gap,
):
    """Vertex-side pairs of each bubble closer than ``distance``, and the clearance.

    Walks every bubble once in its unwrapped frame (:func:`vertex.clearance.unwrap_bubble`, the
    walk of :func:`vertex.clearance.clearance_kernel`). Pair k is the half-edge
    ``vertex_half[k]`` leaving the vertex, the side ``side_half[k]`` of the same bubble it is near
    and their distance ``gap[k]`` [sqrt(A)].

    Returns
    -------
    count : int
        Pairs written (at most ``vertex_half.shape[0]``).
    clearance : float
        Smallest vertex-side distance over all bubbles [sqrt(A)].
    """
    best = np.inf
    count = 0
    for f in range(face_first.shape[0]):
        n = unwrap_bubble(edge_vectors, half_edge_next, face_first[f], points, halves)
        for i in range(n):
            for j in range(n):
                if j == i or j == (i + n - 1) % n:
                    continue
                d = _point_segment(
                    points[i, 0],
                    points[i, 1],
                    points[j, 0],
                    points[j, 1],
                    points[j + 1, 0],
                    points[j + 1, 1],
                )
                if d < best:
                    best = d
                if d < distance and count < vertex_half.shape[0]:
                    vertex_half[count] = halves[i]
                    side_half[count] = halves[j]
                    gap[count] = d
                    count += 1
    return count, best


def _edge_vectors(mesh: Mesh) -> np.ndarray:
    tail, head = mesh.edge_vertices[:, 0], mesh.edge_vertices[:, 1]
    return mesh.positions[head] + mesh.edge_shift * mesh.box - mesh.positions[tail]


def contact_pairs(
    mesh: Mesh, face_first: np.ndarray, distance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(vertex half-edges, side half-edges, distances [sqrt(A)], clearance) closer than
    ``distance`` [sqrt(A)], nearest first; the arrays int64, int64, float of shape (K,)."""
    points = np.empty((2 * mesh.n_edges + 1, 2))
    halves = np.empty(2 * mesh.n_edges, dtype=np.int64)
    vertex_half = np.empty(CAPACITY, dtype=np.int64)
    side_half = np.empty(CAPACITY, dtype=np.int64)
    gap = np.empty(CAPACITY)
    count, best = contact_kernel(
        _edge_vectors(mesh),
        mesh.half_edge_next,
        face_first,
        float(distance),
        points,
        halves,
        vertex_half,
        side_half,
        gap,
    )
    order = np.argsort(gap[:count], kind="stable")
    return vertex_half[order], side_half[order], gap[order], float(best)


@dataclass
class ContactRecord:
    """Outcome of one :func:`resolve_contact`.

    Attributes
    ----------
    bubble : int
        B, whose corner closed.
    vertex, film : int
        v and e2 (the film it came to touch).
    edge : int
        e1, the side of B between them, which the reconnection turns into the C|E film.
    distance : float
        v's distance to e2 [sqrt(A)].
    area_moved : float
        The largest change of one bubble's area [sqrt(A)^2]; 0 when refused.
    refused : bool
    reason : str
    kind : str
        ``"at v"`` (Q at v, P epsilon' along e2', :func:`_in_place`), ``"in place"`` (no vertex
        moved), ``"zip"`` (in place, then B's new corner slid along
        e2 until B's wedge opens, :func:`_zip`), ``"T1"`` (a short e1: the paper's T1) or
        ``"split"``
        (a neck pinched shut, :mod:`vertex.neck`); ``""`` when refused before any was tried.
    new_bubble : int
        The id of the part a split made (-1 otherwise).
    lasting : bool
        A refusal that holds until the topology changes (sides, a neck, bubbles or films not
        distinct); False for one that depends on the positions (a short film, a network the
        reconnection would break), which is tried again at the next scan.
    pair : tuple of int
        (B, D), the bubbles e1 separated before the reconnection; () when refused early.
    back : bool
        The reconnection gave e1 back the pair it separated before the last contact on it
        (``previous`` of :func:`resolve_contact`).
    """

    bubble: int
    vertex: int
    film: int
    edge: int
    distance: float
    area_moved: float = 0.0
    refused: bool = False
    reason: str = ""
    kind: str = ""
    lasting: bool = False
    new_bubble: int = -1
    pair: tuple[int, ...] = ()
    back: bool = False


def _cross(x: np.ndarray, y: np.ndarray) -> float:
    """The z component of x cross y for two 2-vectors."""
    return float(x[0] * y[1] - x[1] * y[0])


def _tail(mesh: Mesh, h: int) -> int:
    return int(mesh.edge_vertices[h >> 1, h & 1])


def _shift(mesh: Mesh, h: int) -> np.ndarray:
    return mesh.edge_shift[h >> 1] * (1 - 2 * (h & 1))


def _areas(mesh: Mesh) -> np.ndarray:
    return face_walk_kernel(
        mesh.positions,
        mesh.edge_vertices,
        mesh.edge_shift,
        mesh.half_edge_next,
        mesh.half_edge_face,
        mesh.box,
    )[0]


def _sides(mesh: Mesh, bubble: int) -> int:
    return int(np.count_nonzero(mesh.half_edge_face == bubble))


def _rewire(mesh: Mesh, h: int) -> tuple[int, int, int, int, np.ndarray]:
    """The connectivity of a T1 on the edge of half-edge ``h`` (its left bubble keeps the tail
    u as its corner), positions untouched. Names as in :mod:`vertex.topology`; returns
    (u, w, c, d, frame), frame the image of w seen from u [box lengths]."""
    nxt, face = mesh.half_edge_next, mesh.half_edge_face
    t = h ^ 1
    u, w = _tail(mesh, h), _tail(mesh, t)
    n, m = int(nxt[h]), int(nxt[t])
    p, q = int(nxt[m ^ 1]) ^ 1, int(nxt[n ^ 1]) ^ 1
    c, d = int(face[m ^ 1]), int(face[n ^ 1])
    frame = _shift(mesh, h).copy()
    for half, vertex, image in ((n, u, frame), (m, w, -frame)):
        mesh.edge_vertices[half >> 1, half & 1] = vertex
        mesh.edge_shift[half >> 1] += image * (1 - 2 * (half & 1))
    nxt[p], nxt[q] = n, m  # the two side bubbles lose the edge
    nxt[m ^ 1], nxt[t] = t, p ^ 1  # c gains it as t
    nxt[n ^ 1], nxt[h] = h, q ^ 1  # d gains it as h
    face[h], face[t] = d, c
    rows = mesh.vertex_half_edges
    rows[u][rows[u] == m] = n
    rows[w][rows[w] == n] = m
    return u, w, c, d, frame


def _commit(mesh: Mesh, work: Mesh) -> None:
    for name in ("positions", "edge_vertices", "edge_shift", "half_edge_face", "half_edge_next"):
        np.copyto(getattr(mesh, name), getattr(work, name))
    mesh.vertex_half_edges = work.vertex_half_edges


def resolve_contact(
    mesh: Mesh,
    vertex_half: int,
    side_half: int,
    distance: float,
    short_length: float = 0.0,
    new_length: float = 0.0,
    contact_distance: float | None = None,
    neck: str = "refuse",
    previous: dict[int, tuple[int, int]] | None = None,
) -> ContactRecord:
    """Reconnect bubble B's closed corner (module docstring), or refuse and leave ``mesh``.

    ``vertex_half`` leaves v along B, ``side_half`` is B's side e2 it touches (as returned by
    :func:`contact_pairs`); ``distance`` [sqrt(A)] their distance. A side e1 shorter than
    ``short_length`` (epsilon) [sqrt(A)] gets the paper's T1 (turned, ``new_length``
    epsilon', the zip if the T1 breaks the network); a longer one is reconnected in place,
    else zipped, else by the T1 (``ORDER``). ``contact_distance`` [sqrt(A)] (the
    scan's, default ``distance``) is how close a corner the reconnection would close must be to
    refuse it. ``neck``: ``"refuse"`` or ``"split"`` (a neck with no corner that can be
    reconnected splits its bubble, :func:`vertex.neck.split_neck`; the mesh's arrays are then
    replaced by larger ones). ``previous``: film -> the pair of bubbles it separated before the
    last contact on it (the caller's memory); a reconnection that would give a film that pair
    back is tried in ``BACK_ORDER``.
    """
    if contact_distance is None:
        contact_distance = distance
    nxt, face = mesh.half_edge_next, mesh.half_edge_face
    bubble = int(face[side_half])
    vertex = _tail(mesh, vertex_half)
    record = ContactRecord(bubble, vertex, side_half >> 1, -1, float(distance))

    def refuse(reason: str, lasting: bool = True) -> ContactRecord:
        record.refused, record.reason, record.lasting = True, reason, lasting
        return record

    h = _corner_side(mesh, vertex_half, side_half)
    if h < 0:
        corner = _neck_corner(mesh, vertex_half, side_half)
        inner = None
        if corner is not None:
            # A neck closes because a corner between them has folded: reconnect that corner.
            inner = resolve_contact(
                mesh, *corner, short_length, new_length, contact_distance, "refuse", previous
            )
            inner.reason = f"neck of vertex {vertex} and film {side_half >> 1}: " + inner.reason
            if not inner.refused or neck != "split":
                return inner
        if neck == "split":
            return _split(mesh, record, vertex_half, side_half, new_length, contact_distance)
        return refuse(
            f"vertex {vertex} meets film {side_half >> 1} of bubble {bubble} away from its "
            "corners (a neck: pinching the bubble in two is effects.film_contact.neck = "
            "'split')"
        )
    record.edge = h >> 1
    m, n = int(nxt[h ^ 1]), int(nxt[h])
    bubbles = (int(face[h]), int(face[h ^ 1]), int(face[m ^ 1]), int(face[n ^ 1]))
    if len(set(bubbles)) < 4:
        return refuse(f"film {h >> 1}: the four bubbles {bubbles} are not distinct")
    films = {h >> 1, n >> 1, m >> 1, (int(nxt[m ^ 1]) ^ 1) >> 1, (int(nxt[n ^ 1]) ^ 1) >> 1}
    if len(films) < 5:
        return refuse(f"film {h >> 1}: its four neighbouring films are not distinct")
    e1 = _edge_vectors(mesh)[h >> 1]
    length = float(np.hypot(e1[0], e1[1]))
    if length < 2.0 * distance:
        return refuse(
            f"film {h >> 1} between vertex {vertex} and film {side_half >> 1} is shorter than "
            "twice their distance: a short film (the T1 rule's), not a closed corner",
            lasting=False,
        )
    for side in bubbles[:2]:
        if _sides(mesh, side) <= 3:
            return refuse(f"bubble {side} has 3 sides and would keep 2")
    before = _areas(mesh)
    reasons = []
    # A side shorter than epsilon is the T1 rule's film: its T1, which gives it epsilon' (a
    # hysteresis of epsilon' - epsilon before it can flip back). In place it would keep its
    # sub-epsilon length and the corner at its other end would close as the first opened:
    # film 207 of the squeezed-triangle case was reconnected back and forth 89 times at
    # 0.19 epsilon, the gap 0.0046 closing alternately at each end.
    record.pair = bubbles[:2]
    record.back = previous is not None and set(previous.get(h >> 1, ())) == set(bubbles[2:])
    order = BACK_ORDER if record.back else ORDER
    order = ("T1", "zip") if length < short_length else order
    for kind in order:
        if kind in ("at v", "in place", "zip"):
            zip_length = None if kind == "in place" else max(new_length, REOPEN * contact_distance)
            work = _in_place(
                mesh,
                h,
                vertex,
                contact_distance,
                zip_length,
                bubble,
                side_half >> 1,
                at_v=max(new_length, REOPEN * contact_distance) if kind == "at v" else None,
            )
            if work is None:
                reasons.append(f"{kind}: it breaks the network or closes a corner of its own")
                continue
        else:
            work = mesh.copy()
            t1 = apply_t1(work, h >> 1, new_length if new_length > 0 else 0.5 * length)
            problem = network_problem(work) if not t1.refused else None
            if t1.refused or problem is not None:
                reasons.append(f"the T1: {t1.reason if t1.refused else problem.message}")
                continue
        _commit(mesh, work)
        record.kind = kind
        record.area_moved = float(np.max(np.abs(_areas(mesh) - before)))
        return record
    return refuse(f"film {h >> 1}: " + "; ".join(reasons), lasting=False)


def _split(
    mesh: Mesh,
    record: ContactRecord,
    vertex_half: int,
    side_half: int,
    new_length: float,
    distance: float,
) -> ContactRecord:
    """Split the pinched bubble (:mod:`vertex.neck`), replacing ``mesh``'s arrays."""
    from .neck import split_neck

    work, split = split_neck(
        mesh,
        int(vertex_half),
        int(side_half),
        new_length if new_length > 0 else 2 * distance,
        distance,
    )
    if work is None:
        record.refused, record.lasting = True, False
        record.reason = f"neck of vertex {record.vertex} and film {record.film}: {split.reason}"
        return record
    for name in (
        "positions",
        "edge_vertices",
        "edge_shift",
        "half_edge_face",
        "half_edge_next",
        "target_area",
    ):
        setattr(mesh, name, getattr(work, name))
    mesh.rebuild_incidence()
    record.kind, record.new_bubble = "split", split.new_bubble
    record.area_moved = split.area_moved
    return record


def _in_place(
    mesh: Mesh,
    h: int,
    vertex: int,
    distance: float,
    zip_length: float | None = None,
    bubble: int = -1,
    film: int = -1,
    at_v: float | None = None,
) -> Mesh | None:
    """The in-place reconnection of the side of half-edge ``h`` on a copy of ``mesh``, or None
    when it would break the network or leave the new film in a closed corner itself (the films
    around it lie in two nearly straight pairs: then both reconnections close a corner, and
    in place they would flip back and forth, step after step).

    ``zip_length`` [sqrt(A)]: the zip (:func:`_zip`, with B = ``bubble`` and e2 = ``film``):
    B's new corner P slides along the rest of e2 until B's wedge there is open by ``REOPEN`` x
    ``distance``, leaving at least ``zip_length`` of e2. None: in place, no vertex moved.

    ``at_v`` [sqrt(A)]: Q goes to v instead of a, and P slides along e2' as in the zip but by
    at least ``at_v`` (epsilon', a T1's new film). Why: before the contact a is a junction of
    two films folded onto each other (e1, e2) and a third (a's), pulled towards v by about one
    line tension: a is the zip point, and the model's own dynamics carry it to v, a's film
    following. The four-fold junction forms at v, and v's third film never leaves v: in place
    (Q at a) instead gives the triangle (a, v, far end of v's third film) from D to E, whose
    corner at a between that film and the new one is a thin wedge (bubble 30's, 7.4 degrees, at
    film 137 of the squeezed-triangle case) that tension closes again within 1e-3 reduced
    time: a reconnection back. At v, E and D keep their films; D and C exchange the triangle
    (a, v, far end of a's film) that a's film sweeps as a moves, B gives the zip's triangle to
    E and its sliver to C."""
    work = mesh.copy()
    u, w, c, d, frame = _rewire(work, h)
    # v and a in u's frame: v is u (e1 leaves v) or w (e1 ends at v).
    u_point = mesh.positions[u].copy()
    w_point = mesh.positions[w] + frame * mesh.box
    v_point, a_point = (u_point, w_point) if vertex == u else (w_point, u_point)
    work.positions[u] = v_point  # P, B's new corner, where v was

    def place(point: np.ndarray) -> None:
        work.positions[w] = point - frame * mesh.box

    place(a_point)  # Q, the other end, where a was: no vertex moves
    if at_v is not None:
        place(v_point)  # Q where the zip ends; P then leaves it along e2'
        if not _zip(work, u, bubble, film, distance, zip_length, least=at_v):
            return None
    elif zip_length is not None and not _zip(work, u, bubble, film, distance, zip_length):
        return None
    if network_problem(work) is not None:
        return None
    # Hysteresis: the corner at e1's other end must be open by twice the contact distance
    # (0.4 epsilon at the defaults), else both corners of e1 are closed, the two pairs of films
    # around it nearly straight, and in place the other corner closes within about 1e-3
    # reduced time (film 137 of the squeezed-triangle case: 50 reconnections back and forth).
    vertex_half, side_half, gap, _ = contact_pairs(
        work, face_first_half_edges(work), REOPEN * distance
    )
    lengths = np.hypot(*_edge_vectors(work).T)
    for k in range(vertex_half.size):
        between = _corner_side(work, int(vertex_half[k]), int(side_half[k]))
        if between >> 1 == h >> 1 and lengths[h >> 1] >= 2.0 * gap[k]:
            return None  # the new film closes a corner of its own
    return work


def _zip(
    work: Mesh,
    vertex: int,
    bubble: int,
    film: int,
    distance: float,
    keep: float,
    least: float = 0.0,
) -> bool:
    """Slide B's new corner P (= v) along the rest e2' of e2, after :func:`_rewire`.

    Why: when B's wedge beyond v (between e2' and B's other film f at v) is closed too, the
    sliver of B does not end at v: the two facing films go on zipping into one (the new film,
    from Q) while the wedge is thinner than the contact distance, and the junction P stops where
    it opens. The squeezed-triangle case: film 137 (0.051) between bubble 30's spike at vertex
    84 and its 3-degree wedge at 83, 0.41 long to vertex 60 and 0.019 wide there; in place
    closes bubble 41's corner at 84 (83 at 0.011 of film 139), the T1 swings film 138 across
    101. P goes to the point of e2' where the wedge is ``REOPEN`` x ``distance`` wide, at most
    to ``keep`` [sqrt(A)] from e2's far end b (epsilon': the length of a T1's new film). P' lies
    on the segment P..b, so the bubble beyond e2 gains only the thin triangle Q, P', b (part of
    B's sliver Q, P, b: P is within ``distance`` of e2 = Q..b); B gives the triangle between f
    and its moved copy to the bubble beyond f, of area 0.5 |f| ``REOPEN`` ``distance`` (the
    base |P P'| times sin of the wedge is the width ``REOPEN`` ``distance``) unless P stops at
    ``keep``. P moves at least ``least`` [sqrt(A)] (the "at v" construction, where the move is
    the new film's length). Returns False (``work`` then to be discarded) when e2' is not
    longer than ``keep`` + ``least`` (no room to zip).
    """
    face = work.half_edge_face
    vectors = _edge_vectors(work)

    def along(half: int) -> np.ndarray:
        return vectors[half >> 1] * (1 - 2 * (half & 1))

    rows = [int(x) for x in work.vertex_half_edges[vertex]]
    leaving = [x for x in rows if face[x] == bubble]
    arriving = [x ^ 1 for x in rows if face[x ^ 1] == bubble]
    if len(leaving) != 1 or len(arriving) != 1:
        return False
    # From P: to b along e2' and to w along f.
    out, back = along(leaving[0]), -along(arriving[0])
    to_b, to_w = (out, back) if leaving[0] >> 1 == film else (back, out)
    length = float(np.hypot(*to_b))
    if length <= keep + least:
        return False
    unit = to_b / length
    sine = abs(_cross(unit, to_w)) / max(float(np.hypot(*to_w)), 1e-300)
    opened = REOPEN * distance / max(sine, 1e-300)
    work.positions[vertex] += min(max(opened, least), length - keep) * unit
    return True


def _neck_corner(mesh: Mesh, vertex_half: int, side_half: int) -> tuple[int, int, float] | None:
    """The most folded corner on the shorter chain of B's sides between a neck's vertex and film.

    Returns the corner pair (vertex half-edge, side half-edge, distance [sqrt(A)]) whose gap is
    the smallest fraction of the side between them, or None when both chains are longer than
    four sides (the bubble folds over a length, not at a corner).
    """
    nxt = mesh.half_edge_next
    chains = []
    for first, stop in (
        (int(vertex_half), int(side_half)),
        (int(nxt[side_half]), int(vertex_half)),
    ):
        chain, h = [], first
        while h != stop and len(chain) <= 4:
            chain.append(h)
            h = int(nxt[h])
        if len(chain) <= 4:
            chains.append(chain)
    if not chains or len(min(chains, key=len)) < 2:
        return None
    chain = min(chains, key=len)
    vectors = _edge_vectors(mesh)
    best, pick = np.inf, None
    for into, out in zip(chain[:-1], chain[1:], strict=True):
        # The corner c between sides ``into`` and ``out``, in c's frame.
        step_in = vectors[into >> 1] * (1 - 2 * (into & 1))
        step_out = vectors[out >> 1] * (1 - 2 * (out & 1))
        tail_in, head_out = -step_in, step_out
        pairs = (
            # tail of ``into`` against side ``out`` (``into`` between them)
            (into, out, _point_segment(*tail_in, 0.0, 0.0, *step_out), step_in),
            # head of ``out`` against side ``into`` (``out`` between them)
            (int(nxt[out]), into, _point_segment(*head_out, *tail_in, 0.0, 0.0), step_out),
        )
        for vertex_of, side, gap, between in pairs:
            ratio = gap / max(float(np.hypot(*between)), 1e-300)
            if ratio < best:
                best, pick = ratio, (vertex_of, side, float(gap))
    return pick


def _corner_side(mesh: Mesh, vertex_half: int, side_half: int) -> int:
    """The side between the pair's vertex and film when it is a corner pair, else -2."""
    nxt = mesh.half_edge_next
    if int(nxt[vertex_half]) == side_half:  # e1 = v -> a, then e2 = a -> b
        return vertex_half
    if int(nxt[nxt[side_half]]) == vertex_half:  # e2 = b -> a, then e1 = a -> v
        return int(nxt[side_half])
    return -2


class ContactWatch:
    """When to scan for contacts: a lower bound on the clearance kept between scans.

    Every point moves at most max |v| dt per step, so a vertex-film distance shrinks by at most
    2 max |v| dt (:mod:`vertex.step_guard`); a scan is due only once the clearance measured at
    the last scan, less what the steps since could have spent, may be below ``distance``.

    Parameters
    ----------
    distance : float
        The contact distance [sqrt(A)], > 0.
    """

    def __init__(self, distance: float) -> None:
        if not distance > 0:
            raise ValueError(f"distance = {distance!r} is not allowed: must be > 0")
        self.distance = float(distance)
        self.budget = 0.0  # clearance lower bound [sqrt(A)]; 0: scan
        self.scans = 0

    def due(self, velocity: np.ndarray, dt: float) -> bool:
        """Spend the step that moved with ``velocity`` (V, 2) [U] for ``dt``; whether to scan."""
        speed = (
            float(np.sqrt(np.max(np.einsum("ij,ij->i", velocity, velocity))))
            if len(velocity)
            else 0.0
        )
        self.budget -= 2.0 * speed * dt
        return self.budget < self.distance

    def forget(self) -> None:
        """Positions or topology changed outside a step: scan next time."""
        self.budget = 0.0
