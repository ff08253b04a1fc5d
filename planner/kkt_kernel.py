"""The eliminated blocks of a Newton step on the card NLP's KKT conditions, as native code.

:class:`planner.kkt_newton.KKTNewton` eliminates, per interval, the stage twists, the
equilibrium rows and the NRB helper (a 27 × 27 block ``A_k``) from each Newton step: it
solves ``A_k Z_k = [B_k | r_k]`` and subtracts ``B_kᵀ Z_k`` from the kept (banded) system.
numpy does that as a batched LAPACK solve plus a dozen scatters and products over the
intervals, about 0.8 ms of a 1.5 ms step at N = 50 (2-core AMD EPYC), most of it the solve of
small matrices. This C loop does the same per interval (the block's entries gathered from
the KKT matrix's nonzeros, Gaussian elimination with partial pivoting on the augmented
``[B_k | r_k]``, back substitution, the product ``B_kᵀ Z_k`` subtracted into the band and its
right-hand side), about twice as fast: it is compiled with ``-O3`` (vectorised loops over
the right-hand sides; at ``-O1`` it was no faster than numpy).

Compiled once per machine like the NLPs' own functions (:mod:`planner.compiled`: the same
cache, compiler and ``PLANNER_COMPILE`` switch) and called through :mod:`ctypes`; where no
library can be had, :func:`available` returns ``None`` and the Newton step runs in numpy
(the same values to rounding: ``tests/test_kkt_kernel.py``).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .compiled import native_functions

__all__ = ["MAX_BLOCK", "MAX_COUPLED", "Eliminator", "available"]

#: Largest eliminated block (rows of ``A_k``) and most kept unknowns a block couples to
#: (columns of ``B_k``) the kernel takes; the card's are 27 and 18 to 22.
MAX_BLOCK = 32
MAX_COUPLED = 64

SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAX_E 32
#define MAX_L 64

/* planner.kkt_kernel: per interval k, A_k Z_k = [B_k | r_k] (A_k E x E, B_k E x nL, W = nL + 1
   columns) by Gaussian elimination with partial pivoting (the first largest pivot, as
   LAPACK's dgetrf), then band[S_k] -= B_k^T Z_k[:, :nL] (symmetric, as A_k is: its upper
   triangle computed and mirrored) and r_S[L_k] -= B_k^T Z_k[:, nL].
   A_k's and B_k's entries: values[src[q]] at local place tgt[q] (row-major), q from off[k]
   to off[k + 1]; A_k's diagonal gets diag[i] added. Row-major, contiguous. Returns 0, k + 1
   if A_k has a zero pivot (singular), -1 if the sizes exceed the buffers. */
static inline __attribute__((always_inline)) int eliminate(
    int64_t N, const int64_t E, const int64_t nL, const double *values, const int64_t *a_off,
    const int64_t *a_tgt, const int64_t *a_src, const int64_t *b_off, const int64_t *b_tgt,
    const int64_t *b_src, const double *diag, const double *r, const int64_t *band_index,
    const int64_t *local, double *band, double *r_S, double *solved) {
    double A[MAX_E * MAX_E], Bk[MAX_E * MAX_L], reduced[MAX_L + 1];
    int64_t W = nL + 1, k, i, j, c, q;
    if (E > MAX_E || nL > MAX_L || E < 1 || nL < 1) return -1;
    for (k = 0; k < N; ++k) {
        double *Z = solved + k * E * W;
        memset(A, 0, sizeof(double) * E * E);
        memset(Bk, 0, sizeof(double) * E * nL);
        for (q = a_off[k]; q < a_off[k + 1]; ++q) A[a_tgt[q]] = values[a_src[q]];
        for (i = 0; i < E; ++i) A[i * E + i] += diag[i];
        for (q = b_off[k]; q < b_off[k + 1]; ++q) Bk[b_tgt[q]] = values[b_src[q]];
        for (i = 0; i < E; ++i) {
            memcpy(Z + i * W, Bk + i * nL, sizeof(double) * nL);
            Z[i * W + nL] = r[k * E + i];
        }
        for (j = 0; j < E; ++j) {
            int64_t p = j;
            double best = fabs(A[j * E + j]), pivot;
            for (i = j + 1; i < E; ++i)
                if (fabs(A[i * E + j]) > best) {
                    best = fabs(A[i * E + j]);
                    p = i;
                }
            if (best == 0.0) return (int)(k + 1);
            if (p != j) {
                for (c = j; c < E; ++c) {
                    double t = A[j * E + c];
                    A[j * E + c] = A[p * E + c];
                    A[p * E + c] = t;
                }
                for (c = 0; c < W; ++c) {
                    double t = Z[j * W + c];
                    Z[j * W + c] = Z[p * W + c];
                    Z[p * W + c] = t;
                }
            }
            pivot = A[j * E + j];
            for (i = j + 1; i < E; ++i) {
                double l = A[i * E + j];
                if (l == 0.0) continue; /* the blocks' zeros (the NRB helper's apart) */
                l /= pivot;
                for (c = j + 1; c < E; ++c) A[i * E + c] -= l * A[j * E + c];
                for (c = 0; c < W; ++c) Z[i * W + c] -= l * Z[j * W + c];
            }
        }
        for (i = E - 1; i >= 0; --i) {
            double inverse = 1.0 / A[i * E + i];
            for (q = i + 1; q < E; ++q) {
                double a = A[i * E + q];
                if (a == 0.0) continue;
                for (c = 0; c < W; ++c) Z[i * W + c] -= a * Z[q * W + c];
            }
            for (c = 0; c < W; ++c) Z[i * W + c] *= inverse;
        }
        for (i = 0; i < nL; ++i) {
            const int64_t *to = band_index + (k * nL + i) * nL;
            for (c = i; c < W; ++c) reduced[c] = 0.0;
            for (q = 0; q < E; ++q) {
                double b = Bk[q * nL + i];
                if (b == 0.0) continue;
                for (c = i; c < W; ++c) reduced[c] += b * Z[q * W + c];
            }
            band[to[i]] -= reduced[i];
            for (c = i + 1; c < nL; ++c) {
                band[to[c]] -= reduced[c];
                band[band_index[(k * nL + c) * nL + i]] -= reduced[c];
            }
            r_S[local[k * nL + i]] -= reduced[nL];
        }
    }
    return 0;
}

/* The card's blocks (E = 27; nL = 18 to 22 with spinning or force-controlled fingertips)
   with their sizes as constants: the loops unrolled and vectorised (a quarter quicker). */
#define ELIMINATE(e, l) \
    eliminate(N, e, l, values, a_off, a_tgt, a_src, b_off, b_tgt, b_src, diag, r, band_index, \
              local, band, r_S, solved)
int planner_kkt_eliminate(int64_t N, int64_t E, int64_t nL, const double *values,
                          const int64_t *a_off, const int64_t *a_tgt, const int64_t *a_src,
                          const int64_t *b_off, const int64_t *b_tgt, const int64_t *b_src,
                          const double *diag, const double *r, const int64_t *band_index,
                          const int64_t *local, double *band, double *r_S, double *solved) {
    if (E == 27) {
        switch (nL) {
            case 18: return ELIMINATE(27, 18);
            case 19: return ELIMINATE(27, 19);
            case 20: return ELIMINATE(27, 20);
            case 21: return ELIMINATE(27, 21);
            case 22: return ELIMINATE(27, 22);
        }
    }
    return ELIMINATE(E, nL);
}

/* After the kept system's solve: z_k = Z_k[:, nL] - Z_k[:, :nL] y[L_k], the eliminated
   unknowns' step (z: N x E). */
void planner_kkt_back(int64_t N, int64_t E, int64_t nL, const double *solved, const double *y,
                      const int64_t *local, double *z) {
    int64_t W = nL + 1, k, i, j;
    for (k = 0; k < N; ++k) {
        const double *Z = solved + k * E * W;
        const int64_t *L = local + k * nL;
        for (i = 0; i < E; ++i) {
            double e = Z[i * W + nL];
            for (j = 0; j < nL; ++j) e -= Z[i * W + j] * y[L[j]];
            z[k * E + i] = e;
        }
    }
}
"""

#: What runs where the kernel cannot be compiled (the warning's words).
INSTEAD = "numpy eliminates the Newton re-solves' interval blocks instead (the same steps, slower)"

#: ``-O3``: the loops over the right-hand sides vectorised (twice numpy's speed; ``-O1`` was
#: no faster than numpy); strict IEEE arithmetic (no fast math: a NaN must stay one).
FLAGS = ("-O3", "-fno-fast-math")

_kernel: Any = None
_loaded = False


def available() -> Any:
    """The compiled kernel's two functions (elimination, back substitution; loaded once per
    process), or ``None``."""
    global _kernel, _loaded
    if not _loaded:
        _loaded = True
        # 64-bit sizes and indices on every platform (a C long is 32 bits on Windows).
        size, pointer = ctypes.c_int64, ctypes.c_void_p
        _kernel = native_functions(
            "planner_kkt_kernel",
            SOURCE,
            INSTEAD,
            FLAGS,
            {
                "planner_kkt_eliminate": (ctypes.c_int, [size] * 3 + [pointer] * 14),
                "planner_kkt_back": (None, [size] * 3 + [pointer] * 4),
            },
        )
    return _kernel


def _by_interval(
    target: NDArray[np.int64], source: NDArray[np.int64], size: int, intervals: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Entries with global targets ``k * size + local`` as per-interval offsets, local
    targets and sources (sorted by interval)."""
    interval = target // size
    order = np.argsort(interval, kind="stable")
    offsets = np.searchsorted(interval[order], np.arange(intervals + 1))
    return (
        np.ascontiguousarray(offsets, dtype=np.int64),
        np.ascontiguousarray(target[order] % size, dtype=np.int64),
        np.ascontiguousarray(source[order], dtype=np.int64),
    )


def _address(a: NDArray[Any]) -> int:
    return int(a.__array_interface__["data"][0])


@dataclass(frozen=True)
class Eliminator:
    """The kernel bound to one NLP's layout (built by :class:`planner.kkt_newton.KKTNewton`).

    Attributes:
        intervals: ``N``.
        block: Rows of each eliminated block ``A_k`` (``E``).
        coupled: Kept unknowns each block couples to (``nL``).
    """

    intervals: int
    block: int
    coupled: int
    function: Any
    a_entries: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
    b_entries: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
    band_index: NDArray[np.int64]
    local: NDArray[np.int64]
    _fixed: tuple[tuple[int, ...], tuple[int, int]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # The index arrays' addresses, taken once: the arrays live as long as this (frozen)
        # object, and are made read-only so that the C loop reads what was checked.
        for a in (*self.a_entries, *self.b_entries, self.band_index, self.local):
            a.flags.writeable = False
        fixed = (
            tuple(_address(a) for a in (*self.a_entries, *self.b_entries)),
            (_address(self.band_index), _address(self.local)),
        )
        object.__setattr__(self, "_fixed", fixed)

    @classmethod
    def build(
        cls,
        intervals: int,
        block: int,
        coupled: int,
        a_target: NDArray[np.int64],
        a_source: NDArray[np.int64],
        b_target: NDArray[np.int64],
        b_source: NDArray[np.int64],
        band_index: NDArray[np.int64],
        local: NDArray[np.int64],
    ) -> Eliminator | None:
        """The kernel for blocks whose entries go to ``a_target`` (into ``(N, E, E)``, flat)
        and ``b_target`` (into ``(N, E, nL)``) from the KKT values at ``a_source`` /
        ``b_source``, subtracting into the band at ``band_index`` ``(N, nL, nL)`` and the
        kept right-hand side at ``local`` ``(N, nL)``; ``None`` where the kernel is not
        available or the blocks exceed :data:`MAX_BLOCK` / :data:`MAX_COUPLED`."""
        if block > MAX_BLOCK or coupled > MAX_COUPLED:
            return None
        function = available()
        if function is None:
            return None
        return cls(
            intervals,
            block,
            coupled,
            function,
            _by_interval(a_target, a_source, block * block, intervals),
            _by_interval(b_target, b_source, block * coupled, intervals),
            np.ascontiguousarray(band_index, dtype=np.int64).reshape(-1),
            np.ascontiguousarray(local, dtype=np.int64).reshape(-1),
        )

    def __call__(
        self,
        values: NDArray[np.float64],
        diagonal: NDArray[np.float64],
        rhs: NDArray[np.float64],
        band: NDArray[np.float64],
        kept_rhs: NDArray[np.float64],
    ) -> NDArray[np.float64] | None:
        """Eliminate every block: ``Z`` ``(N, E, nL + 1)``, with ``B_kᵀ Z_k`` subtracted
        from ``band`` (flat) and ``kept_rhs`` in place; ``None`` if a block is singular.

        ``values`` are the KKT matrix's nonzeros, ``diagonal`` ``(E,)`` what each block's
        diagonal gets added (the regularisation), ``rhs`` ``(N, E)`` the blocks' right-hand
        sides. Every array must be contiguous float64 (the C loop reads them raw).
        """
        N, E, nL = self.intervals, self.block, self.coupled
        arrays = (values, diagonal, rhs, band, kept_rhs)
        if any(a.dtype != np.float64 or not a.flags.c_contiguous for a in arrays):
            raise TypeError("the kernel's arrays must be contiguous float64")
        if rhs.size != N * E or diagonal.size != E:
            raise ValueError("the right-hand sides do not fit the blocks")
        solved = np.empty((N, E, nL + 1))
        entries, (band_index, local) = self._fixed
        status = self.function[0](
            N,
            E,
            nL,
            _address(values),
            *entries,
            _address(diagonal),
            _address(rhs),
            band_index,
            local,
            _address(band),
            _address(kept_rhs),
            _address(solved),
        )
        if status != 0:
            return None
        return solved

    def back(self, solved: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """The eliminated unknowns' step ``z_k = Z_k[:, nL] − Z_k[:, :nL] y[L_k]`` ``(N, E)``,
        from :meth:`__call__`'s ``solved`` and the kept system's solution ``y``."""
        N, E, nL = self.intervals, self.block, self.coupled
        if solved.shape != (N, E, nL + 1) or not solved.flags.c_contiguous:
            raise ValueError("the eliminated blocks do not fit the kernel")
        y = np.ascontiguousarray(y, dtype=np.float64)
        z = np.empty((N, E))
        self.function[1](N, E, nL, _address(solved), _address(y), self._fixed[1][1], _address(z))
        return z
