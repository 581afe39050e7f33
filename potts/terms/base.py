"""The interface every Hamiltonian term follows, and the call counters that show which ran."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from ..lattice import Lattice
from ..state import PottsState

# term name -> number of times its delta kernel was handed to a sweep builder. A term that the
# scene does not list never appears here: tests use this to show it was never compiled in.
KERNEL_REQUESTS: Counter[str] = Counter()


class HamiltonianTerm:
    """One term of the Hamiltonian H.

    A term provides a plain-NumPy :meth:`energy` (the reference) and an ``@njit`` delta kernel for
    the copy of label ``new`` into site ``(y, x)`` (index ``centre`` of the padded labels,
    :mod:`potts.lattice`) currently holding ``old``, with the signature::

        delta(padded, centre, area, sum_x, sum_y, y, x, old, new, params) -> float

    ``params`` is the tuple returned by :meth:`parameters`, passed at call time (so a term may
    change its coefficients between sweeps without recompiling). The kernel is evaluated before
    the copy, on the caches of :class:`~potts.state.PottsState`.
    """

    name: str = "term"

    def energy(self, state: PottsState, lattice: Lattice) -> float:
        """Total energy of the term [J], computed from ``state.labels`` alone where possible."""
        raise NotImplementedError

    def parameters(self) -> tuple:
        """The arrays and scalars the delta kernel needs, in its order."""
        raise NotImplementedError

    def _kernel(self) -> Callable:
        raise NotImplementedError

    def delta_kernel(self) -> Callable:
        """The ``@njit`` delta function of this term (counted in ``KERNEL_REQUESTS``)."""
        KERNEL_REQUESTS[self.name] += 1
        return self._kernel()
