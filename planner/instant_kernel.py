"""Newton's method on one instant's minimum-dissipation objective, as native code.

The simulator (:mod:`planner.simulate`) solves an instant at every stage of its integrator,
and where every contact slides it does so by Newton's method on the exact objective from the
previous stage's answer (:func:`planner.quasistatic._exact_newton`): three or four steps on
a problem of three (planar) or six (spatial) unknowns. In numpy each step is two dozen calls
on arrays of a handful of numbers, about 0.1 ms, and a re-simulation of a plan at N = 50
(:meth:`planner.plan.Plan.verify`, about 1300 instants) spent most of its second there. This
C function runs the same iteration (the same objective, step, damping, line search and
stopping tests) on the same normalised data; :func:`instant_twist` also normalises the
instant and restores the answer's units in C (in Python that cost twice the iteration:
verification at N = 50 went from 0.70 to 0.46 s).

Compiled once per machine like :mod:`planner.kkt_kernel` (:mod:`planner.compiled`: the same
cache, compiler and ``PLANNER_COMPILE`` switch) and called through :mod:`ctypes`; where no
library can be had, :func:`available` returns ``None`` and numpy runs the iteration (the same
answers to rounding: ``tests/test_instant_kernel.py``).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .compiled import native_functions
from .exceptions import InputError

__all__ = [
    "CONVERGED",
    "MAX_CONTACTS",
    "MAX_FREE",
    "RAN_AWAY",
    "Objective",
    "available",
    "exact_newton",
    "instant_twist",
    "min_dissipation",
]

#: Most contacts and most free twist components the kernel takes (its buffers' sizes).
MAX_CONTACTS = 16
MAX_FREE = 6

#: The kernel's status for an iterate it returns as the answer; any other status (a contact
#: that sticks, a line search that fails, a non-finite derivative, the iteration limit) means
#: no answer, as ``None`` from :func:`planner.quasistatic._exact_newton` does.
CONVERGED = 0
#: The continuation's status for an iterate that ran away (the load cannot be held).
RAN_AWAY = 5

SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAX_N 16
#define MAX_K 6

/* planner.instant_kernel: the minimum-dissipation objective in normalised units,
   f(z) = sum_i F_i |s_i|_L - P0 - load . z, s = base - JE z, |s|_L^2 = sum_c w_ic s_ic^2,
   with its gradient and Hessian (planner.quasistatic._objective_numpy), and Newton's method
   on it while every contact slides (planner.quasistatic._exact_newton). */

static double max_abs(int64_t m, const double *x) {
    /* the largest |x_j|, NaN if one is NaN (as numpy's max) */
    double r = 0.0;
    int64_t j;
    for (j = 0; j < m; ++j) {
        double a = fabs(x[j]);
        if (isnan(a)) return a;
        if (a > r) r = a;
    }
    return r;
}

static void objective(int64_t n, int64_t kf, const double *JE, const double *base,
                      const double *lw, const double *force, const double *load, double power0,
                      double eps2, const double *z, double *f, double *g, double *H) {
    int64_t i, c, a, b;
    double value = 0.0;
    memset(g, 0, sizeof(double) * kf);
    memset(H, 0, sizeof(double) * kf * kf);
    for (i = 0; i < n; ++i) {
        double s[3], wt[3], p[MAX_K], sq = 0.0, norm, ai, bi;
        for (c = 0; c < 3; ++c) {
            const double *row = JE + (3 * i + c) * kf;
            double e = base[3 * i + c];
            for (a = 0; a < kf; ++a) e -= row[a] * z[a];
            s[c] = e;
            wt[c] = e * lw[3 * i + c];
            sq += e * wt[c];
        }
        sq += eps2;
        norm = sqrt(sq);
        value += force[i] * norm;
        ai = force[i] / norm;
        bi = ai / sq;
        for (a = 0; a < kf; ++a) {
            double e = 0.0;
            for (c = 0; c < 3; ++c) e += wt[c] * JE[(3 * i + c) * kf + a];
            p[a] = e;
            g[a] -= ai * e;
        }
        /* a_i (JE_i^T W_i JE_i) - (a_i / |s_i|^2) p_i p_i^T */
        for (a = 0; a < kf; ++a)
            for (b = 0; b < kf; ++b) {
                double m = 0.0;
                for (c = 0; c < 3; ++c)
                    m += JE[(3 * i + c) * kf + a] * lw[3 * i + c] * JE[(3 * i + c) * kf + b];
                H[a * kf + b] += ai * m - bi * p[a] * p[b];
            }
    }
    for (a = 0; a < kf; ++a) {
        value -= load[a] * z[a];
        g[a] -= load[a];
    }
    *f = value - power0;
}

/* the objective's value (smoothed by eps2) and whether every contact's slip size (unsmoothed)
   exceeds stick */
static double value_at(int64_t n, int64_t kf, const double *JE, const double *base,
                       const double *lw, const double *force, const double *load, double power0,
                       double eps2, const double *z, double stick, int *sliding) {
    int64_t i, c, a;
    double value = 0.0;
    *sliding = 1;
    for (i = 0; i < n; ++i) {
        double sq = 0.0, norm;
        for (c = 0; c < 3; ++c) {
            const double *row = JE + (3 * i + c) * kf;
            double e = base[3 * i + c];
            for (a = 0; a < kf; ++a) e -= row[a] * z[a];
            sq += e * e * lw[3 * i + c];
        }
        norm = sqrt(sq);
        if (!(norm > stick)) *sliding = 0; /* NaN counts as sticking, as in numpy */
        value += force[i] * (eps2 > 0.0 ? sqrt(sq + eps2) : norm);
    }
    value -= power0;
    for (a = 0; a < kf; ++a) value -= load[a] * z[a];
    return value;
}

/* x = A^-1 b by Gaussian elimination with partial pivoting (first largest pivot, as
   LAPACK's dgesv); 1 if a pivot is exactly zero (numpy's LinAlgError) */
static int lu_solve(int64_t m, const double *A0, const double *b, double *x) {
    double A[MAX_K * MAX_K], y[MAX_K];
    int64_t i, j, c;
    memcpy(A, A0, sizeof(double) * m * m);
    memcpy(y, b, sizeof(double) * m);
    for (j = 0; j < m; ++j) {
        int64_t p = j;
        double best = fabs(A[j * m + j]);
        for (i = j + 1; i < m; ++i)
            if (fabs(A[i * m + j]) > best) {
                best = fabs(A[i * m + j]);
                p = i;
            }
        if (best == 0.0) return 1;
        if (p != j) {
            for (c = 0; c < m; ++c) {
                double t = A[j * m + c];
                A[j * m + c] = A[p * m + c];
                A[p * m + c] = t;
            }
            double t = y[j];
            y[j] = y[p];
            y[p] = t;
        }
        for (i = j + 1; i < m; ++i) {
            double l = A[i * m + j] / A[j * m + j];
            for (c = j + 1; c < m; ++c) A[i * m + c] -= l * A[j * m + c];
            y[i] -= l * y[j];
        }
    }
    for (i = m - 1; i >= 0; --i) {
        double e = y[i];
        for (c = i + 1; c < m; ++c) e -= A[i * m + c] * x[c];
        x[i] = e / A[i * m + i];
    }
    return 0;
}

/* x = (L L^T)^-1 b for A + d I = L L^T; 1 if that is not positive definite (as LAPACK's
   dpotrf, a NaN pivot included) */
static int cholesky_solve(int64_t m, const double *A, double d, const double *b, double *x) {
    double L[MAX_K * MAX_K], y[MAX_K];
    int64_t i, j, c;
    memset(L, 0, sizeof(L));
    for (j = 0; j < m; ++j) {
        double e = A[j * m + j] + d;
        for (c = 0; c < j; ++c) e -= L[j * m + c] * L[j * m + c];
        if (!(e > 0.0)) return 1;
        L[j * m + j] = sqrt(e);
        for (i = j + 1; i < m; ++i) {
            double v = A[i * m + j];
            for (c = 0; c < j; ++c) v -= L[i * m + c] * L[j * m + c];
            L[i * m + j] = v / L[j * m + j];
        }
    }
    for (i = 0; i < m; ++i) {
        double e = b[i];
        for (c = 0; c < i; ++c) e -= L[i * m + c] * y[c];
        y[i] = e / L[i * m + i];
    }
    for (i = m - 1; i >= 0; --i) {
        double e = y[i];
        for (c = i + 1; c < m; ++c) e -= L[c * m + i] * x[c];
        x[i] = e / L[i * m + i];
    }
    return 0;
}

/* planner.quasistatic._newton_step: the Newton step where it descends, else Levenberg
   damping (1e-12 to 1 of the Hessian's largest diagonal entry), else steepest descent */
static void newton_step(int64_t m, const double *H, const double *g, double *step) {
    static const double dampings[4] = {1e-12, 1e-8, 1e-4, 1.0};
    double minus_g[MAX_K], scale = 0.0, slope = 0.0;
    int64_t j, q;
    int finite = 1;
    for (j = 0; j < m; ++j) minus_g[j] = -g[j];
    if (lu_solve(m, H, minus_g, step) == 0) {
        for (j = 0; j < m; ++j) {
            slope += g[j] * step[j];
            if (!isfinite(step[j])) finite = 0;
        }
        if (slope < 0.0 && finite) return;
    }
    for (j = 0; j < m; ++j)
        if (fabs(H[j * m + j]) > scale) scale = fabs(H[j * m + j]);
    if (!(scale > 1e-300)) scale = 1e-300;
    for (q = 0; q < 4; ++q)
        if (cholesky_solve(m, H, dampings[q] * scale, minus_g, step) == 0) return;
    for (j = 0; j < m; ++j) step[j] = minus_g[j] / scale;
}

/* Newton from z (in place) while every contact's slip size exceeds stick. data: JE (3n x kf,
   row-major), base (3n), lw (3n), force (n), load (kf), z (kf), contiguous. Returns 0 with
   the answer in z; 1 a contact sticks at the start; 2 a non-finite gradient or Hessian; 3 a
   line search failed (a contact would stick, or no descent); 4 the iteration limit; -1 the
   sizes exceed the buffers. *iterations: the Newton steps taken. */
static int exact_newton(int64_t n, int64_t kf, const double *JE, const double *base,
                        const double *lw, const double *force, const double *load,
                        double power0, double floor_, double stick, double *z,
                        int64_t *iterations) {
    double f0, g[MAX_K], H[MAX_K * MAX_K], step[MAX_K], trial[MAX_K];
    double previous = INFINITY;
    int64_t it, j;
    int sliding;
    *iterations = 0;
    if (n < 1 || n > MAX_N || kf < 1 || kf > MAX_K) return -1;
    value_at(n, kf, JE, base, lw, force, load, power0, 0.0, z, stick, &sliding);
    if (!sliding) return 1;
    for (it = 0; it < 30; ++it) {
        double largest, slope = 0.0, t = 1.0;
        int found = 0;
        objective(n, kf, JE, base, lw, force, load, power0, 0.0, z, &f0, g, H);
        for (j = 0; j < kf; ++j)
            if (!isfinite(g[j])) return 2;
        for (j = 0; j < kf * kf; ++j)
            if (!isfinite(H[j])) return 2;
        largest = max_abs(kf, g);
        if (largest <= floor_ && largest > 0.5 * previous) return 0;
        newton_step(kf, H, g, step);
        previous = largest;
        for (j = 0; j < kf; ++j) slope += g[j] * step[j];
        slope *= 1e-4;
        while (t > 1e-6) {
            double value;
            for (j = 0; j < kf; ++j) trial[j] = z[j] + t * step[j];
            value = value_at(n, kf, JE, base, lw, force, load, power0, 0.0, trial, stick, &sliding);
            if (sliding && value <= f0 + t * slope + 1e-14 * (1.0 + fabs(f0))) {
                found = 1;
                break;
            }
            t *= 0.5;
        }
        if (!found) return 3;
        memcpy(z, trial, sizeof(double) * kf);
        *iterations = it + 1;
        {
            double moved = 0.0, size;
            for (j = 0; j < kf; ++j) step[j] *= t;
            moved = max_abs(kf, step);
            size = max_abs(kf, z);
            if (moved <= 1e-15 * (1.0 + size)) return 0;
        }
    }
    return 4;
}

int planner_instant_exact_newton(int64_t n, int64_t kf, double power0, double floor_,
                                 double stick, double *data, int64_t *iterations) {
    const double *JE = data, *base = JE + 3 * n * kf, *lw = base + 3 * n;
    const double *force = lw + 3 * n, *load = force + n;
    *iterations = 0;
    if (n < 1 || n > MAX_N || kf < 1 || kf > MAX_K) return -1;
    return exact_newton(n, kf, JE, base, lw, force, load, power0, floor_, stick,
                        (double *)load + kf, iterations);
}

/* planner.quasistatic.solve_instant_twist's fast path, from the instant in SI units: the
   normalisation of planner.quasistatic._Scaled.of, exact_newton from the guess, and the
   answer in SI units again. data, contiguous (one buffer: each pointer passed through ctypes
   costs more than the iteration): J (3n x k, row-major; k = 3 planar, 6 spatial), u (3n),
   force (n), lam (n), wext (k), prescribed (k: the prescribed twist components, NaN where
   free), twist (k: in, the guess; out, the answer), slips (3n, out), the Newton steps taken
   (1, out). Returns exact_newton's status (0: the answer; twist and slips are written only
   then), or -1 for sizes beyond the buffers or no free component. */
int planner_instant_twist(int64_t n, int64_t k, double stick, double *data) {
    const double *J = data, *u = J + 3 * n * k, *force = u + 3 * n, *lam = force + n;
    const double *wext = lam + n, *prescribed = wext + k;
    double *twist = (double *)prescribed + k, *slips = twist + k, *steps = slips + 3 * n;
    int64_t iterations[1] = {0};
    double JE[3 * MAX_N * MAX_K], base[3 * MAX_N], lw[3 * MAX_N], force_hat[MAX_N];
    double load[MAX_K], z[MAX_K], ts[MAX_K], v0[MAX_K];
    double length = 0.0, speed = 0.0, force0 = 0.0, power0 = 0.0, wmax = 0.0;
    int64_t i, j, r, kf = 0, free_[MAX_K];
    int status;
    *steps = 0.0;
    if (n < 1 || n > MAX_N || (k != 3 && k != 6)) return -1;
    /* the rotational twist components: 2 (planar), 3..5 (spatial); each contact's third */
#define ROT_V(j) (k == 3 ? (j) == 2 : (j) >= 3)
    for (j = 0; j < k; ++j) {
        free_[j] = isnan(prescribed[j]);
        kf += free_[j];
    }
    if (kf == 0) return -1;
    /* the length scale: the largest lever (a contact translation per object rotation) or
       λ; the speed scale: the largest fingertip speed or spin times length, or prescribed
       component (rotations times length); the force scale: the largest limit force */
    for (r = 0; r < 3 * n; ++r)
        if (r % 3 != 2)
            for (j = 0; j < k; ++j)
                if (ROT_V(j) && fabs(J[r * k + j]) > length) length = fabs(J[r * k + j]);
    for (i = 0; i < n; ++i)
        if (lam[i] > length) length = lam[i];
    if (!(length > 0.0)) length = 1.0;
    {
        double spin = 0.0;
        for (r = 0; r < 3 * n; ++r) {
            double a = fabs(u[r]);
            if (r % 3 != 2) {
                if (a > speed) speed = a;
            } else if (a > spin) {
                spin = a;
            }
        }
        if (length * spin > speed) speed = length * spin;
    }
    for (j = 0; j < k; ++j)
        if (!free_[j]) {
            double a = fabs(prescribed[j]) * (ROT_V(j) ? length : 1.0);
            if (a > speed) speed = a;
        }
    if (!(speed > 0.0)) speed = 1.0;
    for (i = 0; i < n; ++i)
        if (force[i] > force0) force0 = force[i];
    if (!(force0 > 0.0)) force0 = 1.0;
    for (j = 0; j < k; ++j) {
        ts[j] = ROT_V(j) ? speed / length : speed;
        v0[j] = free_[j] ? 0.0 : prescribed[j] / ts[j];
    }
    /* J_hat = J ts / cs; its free columns (JE), the slips at z = 0 (base) */
    for (r = 0; r < 3 * n; ++r) {
        double cs = r % 3 == 2 ? speed / length : speed, e = u[r] / cs;
        int64_t a = 0;
        for (j = 0; j < k; ++j) {
            double jh = J[r * k + j] * ts[j] / cs;
            if (free_[j])
                JE[r * kf + a++] = jh;
            else
                e -= jh * v0[j];
        }
        base[r] = e;
        lw[r] = r % 3 == 2 ? (lam[r / 3] / length) * (lam[r / 3] / length) : 1.0;
    }
    for (i = 0; i < n; ++i) force_hat[i] = force[i] / force0;
    {
        int64_t a = 0;
        for (j = 0; j < k; ++j) {
            double w = wext[j] / (ROT_V(j) ? force0 * length : force0);
            if (fabs(w) > wmax || isnan(w)) wmax = fabs(w);
            if (free_[j]) {
                load[a] = w;
                z[a++] = twist[j] / ts[j];
            } else {
                power0 += w * v0[j];
            }
        }
    }
    status = exact_newton(n, kf, JE, base, lw, force_hat, load, power0,
                          1e-12 * (1.0 + wmax), stick, z, iterations);
    *steps = (double)iterations[0];
    if (status != 0) return status;
    {
        int64_t a = 0;
        for (j = 0; j < k; ++j) twist[j] = (free_[j] ? z[a++] : v0[j]) * ts[j];
    }
    for (r = 0; r < 3 * n; ++r) {
        double e = base[r];
        int64_t a;
        for (a = 0; a < kf; ++a) e -= JE[r * kf + a] * z[a];
        slips[r] = e * (r % 3 == 2 ? speed / length : speed);
    }
#undef ROT_V
    return 0;
}

/* planner.quasistatic._min_dissipation: damped Newton on the objective smoothed by each of
   the n_stages smoothings eps (in turn) from z (in place), at most 100 steps each. data as
   for planner_instant_exact_newton. Returns 0 with the answer in z; 5 the iterate ran away
   (not finite, or beyond runaway: the load cannot be held); -1 the sizes exceed the buffers.
   *iterations: the Newton steps taken. */
int planner_instant_min_dissipation(int64_t n, int64_t kf, double power0, double floor_,
                                    int64_t n_stages, const double *stages, double runaway,
                                    double *data, int64_t *iterations) {
    const double *JE = data, *base = JE + 3 * n * kf, *lw = base + 3 * n;
    const double *force = lw + 3 * n, *load = force + n;
    double *z = (double *)load + kf;
    double f0, g[MAX_K], H[MAX_K * MAX_K], step[MAX_K], trial[MAX_K];
    int64_t q, it, j;
    int sliding;
    *iterations = 0;
    if (n < 1 || n > MAX_N || kf < 1 || kf > MAX_K) return -1;
    for (q = 0; q < n_stages; ++q) {
        double eps2 = stages[q] * stages[q], previous = INFINITY;
        for (it = 0; it < 100; ++it) {
            double largest, slope = 0.0, t = 1.0, moved, size;
            objective(n, kf, JE, base, lw, force, load, power0, eps2, z, &f0, g, H);
            newton_step(kf, H, g, step);
            largest = max_abs(kf, g);
            if (largest <= floor_ && largest > 0.5 * previous) break;
            previous = largest;
            for (j = 0; j < kf; ++j) slope += g[j] * step[j];
            while (t > 1e-12) {
                double value;
                for (j = 0; j < kf; ++j) trial[j] = z[j] + t * step[j];
                value = value_at(n, kf, JE, base, lw, force, load, power0, eps2, trial, -1.0,
                                 &sliding);
                if (value <= f0 + 1e-4 * t * slope) break;
                t *= 0.5;
            }
            for (j = 0; j < kf; ++j) {
                step[j] *= t;
                z[j] += step[j];
            }
            *iterations += 1;
            size = max_abs(kf, z);
            if (!(size <= runaway)) return 5; /* NaN, infinity or beyond runaway */
            moved = max_abs(kf, step);
            if (moved <= 1e-14 * (1.0 + size)) break;
        }
    }
    return 0;
}
"""

#: What runs where the kernel cannot be compiled (the warning's words).
INSTEAD = "numpy runs the simulator's Newton iterations instead (the same answers, slower)"

#: ``-O2``, strict IEEE arithmetic (no fast math: the NaN tests must stay).
FLAGS = ("-O2", "-fno-fast-math")

_kernel: Any = None
_loaded = False


def available() -> Any:
    """The compiled kernel's three functions (exact Newton, continuation, the instant's twist
    from its SI data; loaded once per process), or ``None``."""
    global _kernel, _loaded
    if not _loaded:
        _loaded = True
        size, real, pointer = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p
        _kernel = native_functions(
            "planner_instant_kernel",
            SOURCE,
            INSTEAD,
            FLAGS,
            {
                "planner_instant_exact_newton": (
                    ctypes.c_int,
                    [size] * 2 + [real] * 3 + [pointer] * 2,
                ),
                "planner_instant_min_dissipation": (
                    ctypes.c_int,
                    [size] * 2 + [real] * 2 + [size, pointer, real] + [pointer] * 2,
                ),
                "planner_instant_twist": (ctypes.c_int, [size] * 2 + [real, pointer]),
            },
        )
    return _kernel


@dataclass(frozen=True)
class Objective:
    """An instant's minimum-dissipation objective in normalised units (see the C source).

    Attributes:
        JE: ``(3n, kf)`` the contacts' slip rates per free twist component.
        base: ``(3n,)`` the slips with the free twist zero.
        lam_weights: ``(n, 3)`` the diagonal of each contact's ``diag(1, 1, λ²)``.
        force: ``(n,)`` the contacts' limit forces ``μ f_n``.
        load: ``(kf,)`` the external load's free components.
        power0: The load's power on the prescribed twist.
        gradient_floor: The gradient size counted as converged.
    """

    JE: NDArray[np.float64]
    base: NDArray[np.float64]
    lam_weights: NDArray[np.float64]
    force: NDArray[np.float64]
    load: NDArray[np.float64]
    power0: float
    gradient_floor: float

    def data(self, z: NDArray[np.float64]) -> tuple[int, int, NDArray[np.float64]]:
        """``(n, kf, buffer)``: the kernel's contiguous input with the start ``z`` last
        (where it leaves its answer), the sizes refused beyond its buffers."""
        n, kf = self.force.size, z.size
        if n > MAX_CONTACTS or kf > MAX_FREE:
            raise InputError(
                "force",
                f"{n} contacts, {kf} free twist components",
                f"at most {MAX_CONTACTS} contacts and {MAX_FREE} free components (the "
                "kernel's buffers)",
            )
        parts = [self.JE.reshape(-1), self.base, self.lam_weights.reshape(-1), self.force]
        return n, kf, np.concatenate([*parts, self.load, z], dtype=np.float64)


def exact_newton(
    kernel: Any, objective: Objective, stick: float, z: NDArray[np.float64]
) -> tuple[int, NDArray[np.float64], int]:
    """Newton's method on ``objective`` from ``z`` while every contact's slip size exceeds
    ``stick`` (normalised).

    Returns ``(status, z, iterations)``: :data:`CONVERGED` with the answer ``z``, or another
    status (see the C source) with the last iterate.
    """
    n, kf, data = objective.data(z)
    steps = ctypes.c_int64(0)
    status = kernel[0](
        n,
        kf,
        objective.power0,
        objective.gradient_floor,
        stick,
        data.__array_interface__["data"][0],
        ctypes.addressof(steps),
    )
    return int(status), data[-kf:].copy(), int(steps.value)


def min_dissipation(
    kernel: Any,
    objective: Objective,
    smoothings: NDArray[np.float64],
    runaway: float,
    z: NDArray[np.float64],
) -> tuple[int, NDArray[np.float64], int]:
    """The smoothing continuation on ``objective`` from ``z`` through ``smoothings`` in turn,
    refusing iterates beyond ``runaway``.

    Returns ``(status, z, iterations)``: :data:`CONVERGED` with the last stage's answer, or
    :data:`RAN_AWAY` with the iterate that did.
    """
    n, kf, data = objective.data(z)
    stages = np.ascontiguousarray(smoothings, dtype=np.float64)
    steps = ctypes.c_int64(0)
    status = kernel[1](
        n,
        kf,
        objective.power0,
        objective.gradient_floor,
        stages.size,
        stages.__array_interface__["data"][0],
        runaway,
        data.__array_interface__["data"][0],
        ctypes.addressof(steps),
    )
    return int(status), data[-kf:].copy(), int(steps.value)


@functools.lru_cache(maxsize=8)
def _all_free_marks(k: int) -> NDArray[np.float64]:
    """``(k,)`` NaN: no twist component prescribed (read-only, shared)."""
    marks = np.full(k, np.nan)
    marks.flags.writeable = False
    return marks


def instant_twist(
    kernel: Any,
    jacobian: NDArray[np.float64],
    fingertip_twists: NDArray[np.float64],
    force: NDArray[np.float64],
    lam: NDArray[np.float64],
    external_wrench: NDArray[np.float64],
    prescribed: dict[int, float],
    guess: NDArray[np.float64],
    stick: float,
) -> tuple[int, NDArray[np.float64], NDArray[np.float64], int]:
    """An instant's object twist and slips by Newton's method from ``guess``, all in C: the
    normalisation (:class:`planner.quasistatic._Scaled`), the iteration of
    :func:`exact_newton` while every contact's normalised slip size exceeds ``stick``, and
    the answer in SI units.

    Args:
        jacobian: ``(3n, k)`` the grasp Jacobian (``k`` = 3 or 6).
        fingertip_twists: ``(3n,)`` [m/s, rad/s] (this and the other arrays one-dimensional).
        force, lam: ``(n,)`` the contacts' limit forces [N] and ``λ`` [m].
        external_wrench: ``(k,)`` [N, N·m].
        prescribed: ``{component: value}`` of the twist fixed from outside.
        guess: ``(k,)`` the starting twist [m/s, rad/s] (its prescribed components unused).
        stick: The normalised slip size below which a contact counts as sticking.

    Returns ``(status, twist (k,) [m/s, rad/s], slips (n, 3), iterations)``: the answer where
    ``status`` is :data:`CONVERGED`; else no answer (the outputs are then meaningless).
    """
    m, k = jacobian.shape
    n = m // 3
    if n > MAX_CONTACTS or k not in (3, 6):
        raise InputError(
            "jacobian",
            f"array of shape {jacobian.shape}",
            f"shape (3n, 3) or (3n, 6) with n at most {MAX_CONTACTS} (the kernel's buffers)",
        )
    if prescribed:
        marks = np.full(k, np.nan)
        for i, v in prescribed.items():
            marks[i] = v
    else:
        marks = _all_free_marks(k)
    parts = (jacobian.reshape(-1), fingertip_twists, force, lam, external_wrench, marks, guess)
    try:
        data = np.concatenate((*parts, np.empty(3 * n + 1)), dtype=np.float64)
    except ValueError:  # not one-dimensional (np.ravel would cost more than the iteration)
        raise InputError(
            "fingertip_twists, force, lam, external_wrench, guess",
            f"shapes {[np.shape(a) for a in parts[1:5]] + [np.shape(guess)]}",
            "one-dimensional arrays",
        ) from None
    if data.size != m * k + 2 * m + 2 * n + 3 * k + 1:  # a part of the wrong size: which
        names = ("fingertip_twists", "force", "lam", "external_wrench", "", "guess")
        for name, a, size in zip(names, parts[1:], (m, n, n, k, k, k), strict=True):
            if np.size(a) != size:
                raise InputError(name, f"{np.size(a)} entries", f"{size} entries")
    status = kernel[2](n, k, stick, data.__array_interface__["data"][0])
    out = data[-(k + 3 * n + 1) :]
    return int(status), out[:k].copy(), out[k:-1].reshape(n, 3).copy(), int(out[-1])
