"""Bipartite matching of equations (rows) to unknowns (columns).

Every pass that matches equations to unknowns uses this module: the structural check
(pass 3), the BLT sorting and the check of a torn loop (pass 6) and the conversion of
cancellations (pass 4b) take a :func:`maximum_matching`; Pantelides' index reduction
(pass 4) and the initial conditions grow a matching one equation at a time with
:func:`augment`, the search that :func:`maximum_matching` is built on.

Both searches are iterative: an augmenting path as long as the model (a chain of
thousands of equations) needs no deep Python stack. Both are deterministic: rows and
columns are visited in a fixed order, so the matching, and every choice built on it
(states, tears), is the same in every process.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Iterator, MutableMapping, Sequence
from typing import TypeVar

from backsim.compiler.errors import GraphError

__all__ = ["augment", "unmarked", "maximum_matching"]

Row = TypeVar("Row", bound=Hashable)
Col = TypeVar("Col", bound=Hashable)


def augment(
    start: Row,
    columns: Callable[[Row], Iterable[Col]],
    mate: MutableMapping[Col, Row],
) -> bool:
    """Match the unmatched row ``start`` along an augmenting path, if there is one.

    A depth-first search from ``start``: the columns ``columns(row)`` yields are tried in
    order; a free column ends the path, a matched one continues from the row it is
    matched to. On success every row along the path takes the column that led on from
    it, so one more row is matched and the matched rows stay matched.

    ``columns`` decides the search: which columns of a row are admissible, and which
    marks the search leaves (a generator reads and sets them as it is iterated, so a
    mark set deeper in the search is seen by the rows above). Marking each column when
    it is yielded and yielding only unmarked ones is Kuhn's search; the marks left by a
    failed search are the rows and columns it reached (Pantelides' structurally
    singular subset).

    Parameters
    ----------
    start : hashable
        The row to match; it must not be matched in ``mate``.
    columns : callable
        ``columns(row)`` -> the admissible columns of ``row``, in the order to try
        them. Called once for each row the search reaches, when it reaches it.
    mate : mutable mapping
        Column -> the row it is matched to; a column that is not a key is free.
        Updated in place on success; unchanged on failure.

    Returns
    -------
    found : bool
        True if ``start`` is matched now.

    References
    ----------
    .. [1] H. W. Kuhn, "The Hungarian method for the assignment problem", Naval
       Research Logistics Quarterly 2 (1955) 83-97.
    .. [2] C. C. Pantelides, "The consistent initialization of differential-algebraic
       systems", SIAM J. Sci. Stat. Comput. 9 (1988) 213-231.

    Examples
    --------
    Row 1 can take column 0 only; row 0, which holds it, moves on to column 1:

    >>> incidence = [[0, 1], [0]]
    >>> mate = {0: 0}
    >>> augment(1, unmarked(incidence, set()), mate)
    True
    >>> dict(sorted(mate.items()))
    {0: 1, 1: 0}

    A third row, on column 1 only, finds no path: the search reaches both columns,
    and both are held by rows that have no other.

    >>> marks = set()
    >>> augment(2, unmarked([[0, 1], [0], [1]], marks), mate), sorted(marks)
    (False, [0, 1])
    """
    frames: list[tuple[Row, Iterator[Col]]] = [(start, iter(columns(start)))]
    path: list[Col] = []  # path[k]: the column frame k went on through
    while frames:
        _, candidates = frames[-1]
        col = next(candidates, None)
        if col is None:  # (no column is None: columns are indices or nodes)
            frames.pop()
            if path:
                path.pop()
            continue
        path.append(col)
        owner = mate.get(col)
        if owner is None:
            for (r, _), c in zip(frames, path):
                mate[c] = r
            return True
        frames.append((owner, iter(columns(owner))))
    return False


def unmarked(adjacency: Sequence[Iterable[Col]], marks: set[Col]) -> Callable[[int], Iterator[Col]]:
    """The columns of Kuhn's search for :func:`augment`: ``adjacency[row]`` in order,
    each column once per search (``marks`` holds those tried; pass a new set for each
    search)."""

    def columns(row: int) -> Iterator[Col]:
        for col in adjacency[row]:
            if col not in marks:
                marks.add(col)
                yield col

    return columns


def maximum_matching(
    incidence: Sequence[Iterable[int]], n_cols: int
) -> tuple[dict[int, int], dict[int, int]]:
    """A maximum matching of a bipartite graph, by Hopcroft and Karp's algorithm.

    Each phase finds the shortest augmenting paths from all unmatched rows at once (a
    breadth-first search in layers) and augments along a maximal set of disjoint ones
    (:func:`augment`, restricted to the layers). The rows are taken in ascending order
    and the columns of a row in ascending order, as in networkx's
    ``hopcroft_karp_matching``, which chooses the same matching.

    Parameters
    ----------
    incidence : sequence of iterables of int
        ``incidence[i]``: the columns (``0 <= j < n_cols``) row ``i`` is incident to.
    n_cols : int
        The number of columns.

    Returns
    -------
    row_to_col, col_to_row : dict
        The matching both ways; an unmatched row or column is not a key. The keys of
        ``row_to_col`` are in ascending order.

    Raises
    ------
    GraphError
        A row names a column outside ``0 .. n_cols - 1`` (a ``ValueError``).

    Notes
    -----
    ``O(E sqrt(V))`` time for ``E`` edges and ``V`` rows and columns. The matching is
    perfect if ``len(row_to_col) == len(incidence) == n_cols``.

    References
    ----------
    .. [1] J. E. Hopcroft and R. M. Karp, "An n^(5/2) algorithm for maximum matchings
       in bipartite graphs", SIAM J. Comput. 2 (1973) 225-231.

    Examples
    --------
    Three equations in three unknowns; the first two share unknown 0:

    >>> row_to_col, col_to_row = maximum_matching([{0}, {0, 1}, {1, 2}], 3)
    >>> row_to_col
    {0: 0, 1: 1, 2: 2}

    Two equations in one unknown: one stays unmatched (over-determined):

    >>> maximum_matching([{0}, {0}], 1)
    ({0: 0}, {0: 0})
    """
    adjacency = [sorted(cols) for cols in incidence]
    for i, cols in enumerate(adjacency):
        if cols and (cols[0] < 0 or cols[-1] >= n_cols):
            bad = cols[0] if cols[0] < 0 else cols[-1]
            raise GraphError(f"row {i} names column {bad}, outside 0 .. {n_cols - 1}")
    row_of: dict[int, int] = {}  # column -> row
    matched: set[int] = set()
    while _phase(adjacency, row_of, matched):
        pass
    col_of = {row: col for col, row in row_of.items()}
    row_to_col = {row: col_of[row] for row in range(len(adjacency)) if row in col_of}
    return row_to_col, {col: row for row, col in row_to_col.items()}


def _phase(adjacency: list[list[int]], row_of: dict[int, int], matched: set[int]) -> bool:
    """One phase of Hopcroft-Karp: augment along disjoint shortest paths; False if
    there is none (the matching is maximum)."""
    layer, free_layer = _layers(adjacency, row_of, matched)
    if free_layer == math.inf:
        return False

    def layered(row: int) -> Iterator[int]:
        for col in adjacency[row]:
            owner = row_of.get(col)
            if (free_layer if owner is None else layer[owner]) == layer[row] + 1:
                yield col
        layer[row] = math.inf  # a dead end for the rest of this phase

    for row in range(len(adjacency)):
        if row not in matched and augment(row, layered, row_of):
            matched.add(row)
    return True


def _layers(
    adjacency: list[list[int]], row_of: dict[int, int], matched: set[int]
) -> tuple[dict[int, float], float]:
    """Breadth-first layers of the rows along alternating paths from the unmatched
    rows (layer 0), and the layer at which a free column is first reached (inf if
    none: the matching is maximum)."""
    layer: dict[int, float] = {}
    queue: deque[int] = deque()
    for row in range(len(adjacency)):
        if row in matched:
            layer[row] = math.inf
        else:
            layer[row] = 0
            queue.append(row)
    free_layer = math.inf
    while queue:
        row = queue.popleft()
        if layer[row] >= free_layer:
            continue
        for col in adjacency[row]:
            owner = row_of.get(col)
            if owner is None:
                free_layer = min(free_layer, layer[row] + 1)
            elif layer[owner] == math.inf:
                layer[owner] = layer[row] + 1
                queue.append(owner)
    return layer, free_layer
