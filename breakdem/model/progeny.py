"""Size distribution of body-breakage progeny (Tavares 2022, Eqs. 16-18).

All proportions here are fractions (the paper prints %): t10, tn and the
cumulative progeny distribution B(x) = mass fraction of the fragments finer
than x·d, with x = D/d the fragment size D relative to the parent size d.
B(1) = 1.

- Eq. 16: ``tn(t10) = I_{t10}(αn, βn)``, the regularized incomplete beta
  function (``scipy.special.betainc``); tn is the fraction finer than 1/n
  of the parent size.  Table 2 gives default αn, βn for n = 1.2 … 75.
- Eq. 17: B(x; t10) interpolates the points (1/n, tn), (1/10, t10) and
  (1, 1).  The paper uses a cubic spline; breakdem uses the monotone
  piecewise cubic Hermite interpolant (PCHIP, ``scipy.interpolate.
  PchipInterpolator``) of ln B against ln x.  Why: a cumulative
  distribution must not decrease (a cubic spline through steep tn points can
  overshoot, giving negative mass in a size class), PCHIP keeps monotone data
  monotone and never overshoots; log-log coordinates because progeny
  distributions are close to power laws at the fine end (Gaudin-Schuhmann),
  so they are nearly straight there and PCHIP follows them, and because
  Fig. 14 of the paper is drawn that way.  Below the finest marker (x <
  1/75) B continues as the power law of the last interval (same log-log
  slope), so B → 0 as x → 0.  For very small t10 (below about 1e-4) Table 2's
  curves cross (t4 < t10, since α4 > 1); the node values are then made
  monotone by a running maximum from the fine end.
- Eq. 18: below a fixed fragment size D* (not relative: the distribution is
  "non-normalizable" there) B(D) = B(D*) (D/D*)^η.  For a parent finer than
  D* the power law is attached at the parent size (x* = min(D*/d, 1)).

Progeny generation in DEM samples fragment sizes from B:
:func:`progeny_cdf` gives B on arrays of x and t10 (broadcast together) and
:func:`progeny_size_quantile` the inverse (x at which B reaches a value).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.special import betainc

from breakdem import data
from breakdem.model._checks import as_array, fraction, positive


def _table2():
    rows = data.read_table(2)
    return (np.array([float(r["n"]) for r in rows]), np.array([float(r["alpha_n"]) for r in rows]),
            np.array([float(r["beta_n"]) for r in rows]))


TABLE2_N, TABLE2_ALPHA, TABLE2_BETA = _table2()   # Tavares 2022, Table 2 (n ascending)
_CHUNK = 65536  # unique t10 values interpolated at once (bounds memory)


def _tn_parameters(n, alpha, beta):
    n = positive(TABLE2_N if n is None else n, "n").ravel()
    alpha = positive(TABLE2_ALPHA if alpha is None else alpha, "alpha").ravel()
    beta = positive(TABLE2_BETA if beta is None else beta, "beta").ravel()
    if not (n.size == alpha.size == beta.size):
        raise ValueError("n, alpha and beta (Eq. 16) must have the same length")
    if np.any(n <= 1.0) or np.any(np.diff(n) <= 0) or np.any(n == 10.0):
        raise ValueError(f"n (Eq. 16) must increase strictly, exceed 1 and not contain 10, got {n}")
    return n, alpha, beta


def tn_from_t10(t10, n=None, alpha=None, beta=None):
    """tn, the fraction finer than 1/n of the parent size, from t10 (Tavares 2022, Eq. 16).

    ``tn = I_{t10}(αn, βn)`` (regularized incomplete beta function; the paper's
    ``100 · I_{t10/100}`` in %).  ``t10`` a fraction, scalar or array; ``n``,
    ``alpha``, ``beta`` default to Table 2.  Returns shape ``t10.shape + (len(n),)``.
    """
    t = fraction(t10, "t10")
    n, alpha, beta = _tn_parameters(n, alpha, beta)
    return betainc(alpha, beta, t[..., None])


class _Interpolant:
    """Eq. 17 for a set of t10 values: log-log PCHIP through the tn nodes, plus Eq. 18."""

    def __init__(self, t10, n, alpha, beta):
        # Nodes in ascending x: 1/n for the largest n first, … 1/10 (t10) …, then x = 1.
        x_nodes = np.concatenate([1.0 / n[n > 10][::-1], [0.1], 1.0 / n[n < 10][::-1], [1.0]])
        tn = betainc(alpha, beta, t10[:, None])                           # (m, len(n))
        values = np.concatenate([tn[:, n > 10][:, ::-1], t10[:, None], tn[:, n < 10][:, ::-1],
                                 np.ones((t10.size, 1))], axis=1)       # ascending x
        values = np.maximum.accumulate(values, axis=1)                    # monotone nodes
        self.log_x = np.log(x_nodes)
        self.log_b = np.log(values).T                                     # (nodes, m)
        self.spline = PchipInterpolator(self.log_x, self.log_b, axis=0, extrapolate=False)
        # fine-end power law: the log-log slope of the finest interval
        self.fine_slope = (self.log_b[1] - self.log_b[0]) / (self.log_x[1] - self.log_x[0])

    def log_cdf(self, log_x, column):
        """ln B(x) for pairs (x, column), x ≤ 1."""
        c = self.spline.c                                                 # (4, intervals, m)
        interval = np.clip(np.searchsorted(self.log_x, log_x, side="right") - 1, 0, c.shape[1] - 1)
        dx = log_x - self.log_x[interval]
        cubic = ((c[0, interval, column] * dx + c[1, interval, column]) * dx
                 + c[2, interval, column]) * dx + c[3, interval, column]
        fine = self.log_b[0, column] + self.fine_slope[column] * (log_x - self.log_x[0])
        return np.where(log_x < self.log_x[0], fine, np.minimum(cubic, 0.0))


def _non_normalizable(parent_size, D_star, eta):
    """x* = min(D*/d, 1) and η, or (None, None) when Eq. 18 does not apply."""
    if D_star is None and eta is None:
        return None, None
    if D_star is None or eta is None or parent_size is None:
        raise ValueError("Eq. 18 needs D_star, eta and parent_size together")
    x_star = np.minimum(positive(D_star, "D_star") / positive(parent_size, "parent_size"), 1.0)
    return x_star, positive(eta, "eta")


def _prepare(t10, n, alpha, beta, *arrays):
    t = fraction(t10, "t10")
    n, alpha, beta = _tn_parameters(n, alpha, beta)
    shape = np.broadcast_shapes(t.shape, *(np.shape(a) for a in arrays if a is not None))
    t = np.broadcast_to(t, shape).ravel()
    unique, column = np.unique(t, return_inverse=True)
    return shape, t, unique, column.ravel(), (n, alpha, beta)


def _flat(value, shape):
    return None if value is None else np.broadcast_to(np.asarray(value, dtype=float), shape).ravel()


def _log_cdf(table, log_x, col, log_x_star, eta):
    """ln B for pairs (x, column) with x < 1: Eq. 17, and Eq. 18 below x* where given."""
    log_b = table.log_cdf(log_x, col)
    if log_x_star is None:
        return log_b
    at_star = table.log_cdf(log_x_star, col)
    return np.where(log_x < log_x_star, at_star + eta * (log_x - log_x_star), log_b)


def _chunks(unique, column, t, mask, params):
    """(selected flat indices, interpolant, its columns) per chunk of unique t10 values."""
    for start in range(0, unique.size, _CHUNK):
        chunk = unique[start:start + _CHUNK]
        selected = np.flatnonzero((column >= start) & (column < start + chunk.size) & mask & (t > 0.0))
        if selected.size:
            # t10 = 0 rows are never selected; 1e-300 keeps their unused columns finite
            yield selected, _Interpolant(np.where(chunk > 0.0, chunk, 1e-300), *params), \
                column[selected] - start


def progeny_cdf(x, t10, *, parent_size=None, D_star=None, eta=None, n=None, alpha=None, beta=None):
    """Cumulative progeny size distribution B(x; t10), a fraction (Tavares 2022, Eqs. 16-18).

    ``x`` = D/d, fragment size over parent size (≥ 0; B = 1 for x ≥ 1);
    ``t10`` a fraction; both broadcast together (use ``x[None, :]`` and
    ``t10[:, None]`` for a table).  ``n``, ``alpha``, ``beta``: Eq. 16
    parameters (default Table 2).  With ``D_star`` [m], ``eta`` and
    ``parent_size`` d [m] (all three, broadcastable) the fine end below D*
    follows Eq. 18.  t10 = 0 (no breakage) gives B = 0 below x = 1.
    Interpolation: see the module docstring (log-log PCHIP).
    """
    xx = as_array(x, "x")
    if (xx < 0).any():
        raise ValueError("x (relative fragment size) must be ≥ 0")
    shape, t, unique, column, params = _prepare(t10, n, alpha, beta, xx, parent_size, D_star, eta)
    xx = np.broadcast_to(xx, shape).ravel()
    x_star, exponent = _non_normalizable(_flat(parent_size, shape), _flat(D_star, shape),
                                         _flat(eta, shape))
    out = np.where(xx >= 1.0, 1.0, 0.0)
    for selected, table, col in _chunks(unique, column, t, (xx < 1.0) & (xx > 0.0), params):
        log_xs = None if x_star is None else np.log(x_star[selected])
        eta_s = None if x_star is None else exponent[selected]
        out[selected] = np.exp(_log_cdf(table, np.log(xx[selected]), col, log_xs, eta_s))
    return out.reshape(shape)


def progeny_size_quantile(probability, t10, *, parent_size=None, D_star=None, eta=None,
                          n=None, alpha=None, beta=None, iterations=64):
    """Relative fragment size x at which B(x; t10) reaches ``probability`` (inverse of Eqs. 17-18).

    For sampling fragment sizes: ``x = progeny_size_quantile(rng.random(N), t10)``
    gives sizes relative to the parent distributed as B by mass (the fraction
    of progeny *mass* below x is ``probability``).  Arguments as in
    :func:`progeny_cdf`.  Vectorised bisection on ln x in [ln 1e-300, 0]:
    ``iterations`` = 64 halvings leave a relative error in x of about 4e-17.
    Where B is flat (Table 2's nodes made monotone) the smallest such x is
    returned; t10 = 0 gives 1 (no breakage: all mass at the parent size).
    """
    p = fraction(probability, "probability")
    shape, t, unique, column, params = _prepare(t10, n, alpha, beta, p, parent_size, D_star, eta)
    p = np.broadcast_to(p, shape).ravel()
    x_star, exponent = _non_normalizable(_flat(parent_size, shape), _flat(D_star, shape),
                                         _flat(eta, shape))
    x = np.where(t <= 0.0, 1.0, 0.0)
    for selected, table, col in _chunks(unique, column, t, p > 0.0, params):
        log_xs = None if x_star is None else np.log(x_star[selected])
        eta_s = None if x_star is None else exponent[selected]
        log_p = np.log(p[selected])
        lo = np.full(selected.size, np.log(1e-300))
        hi = np.zeros(selected.size)
        for _ in range(int(iterations)):
            mid = 0.5 * (lo + hi)
            below = _log_cdf(table, mid, col, log_xs, eta_s) < log_p
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        x[selected] = np.exp(hi)
    return x.reshape(shape)
