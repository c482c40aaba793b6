"""Two-sample tests with numpy only (scipy is not a dependency).

- Brown-Forsythe (Levene's test about the median) for equal variances: a one-way ANOVA on
  |x - median|, F with (k-1, N-k) degrees of freedom. Robust to the skewed, non-normal
  picked-mass distributions a tangle produces.
- Welch's t test for means (unequal variances), t with Welch-Satterthwaite dof.
- Mann-Whitney U (normal approximation with tie correction) as the rank-based check.
p-values from the regularised incomplete beta function (continued fraction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def _betacf(a: float, b: float, x: float) -> float:
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-14:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_two_sided_p(t: float, dof: float) -> float:
    if not math.isfinite(t):
        return 0.0 if math.isinf(t) else math.nan
    return betainc(dof / 2.0, 0.5, dof / (dof + t * t))


def f_upper_p(f: float, d1: float, d2: float) -> float:
    if not math.isfinite(f):
        return 0.0 if math.isinf(f) else math.nan
    if f <= 0:
        return 1.0
    return betainc(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f))


@dataclass(frozen=True)
class TestResult:
    name: str
    statistic: float
    p: float
    dof: tuple[float, ...] = ()

    def fmt(self) -> str:
        return f"{self.name} {self.statistic:.2f}, p = {self.p:.3g}"


def brown_forsythe(*groups: np.ndarray) -> TestResult:
    gs = [np.asarray(g, dtype=float) for g in groups if len(g) > 0]
    if len(gs) < 2 or any(len(g) < 3 for g in gs):  # n = 2: both deviations equal, F degenerate
        return TestResult("Brown-Forsythe F", math.nan, math.nan)
    return _anova("Brown-Forsythe F", [np.abs(g - np.median(g)) for g in gs])


def stratified_brown_forsythe(strata: list[tuple[np.ndarray, ...]],
                              relative: bool = False) -> TestResult:
    """Brown-Forsythe pooled over strata (e.g. leg lengths): each cell's absolute deviations
    from its own median, pooled per group across strata, then the one-way ANOVA. Spread is
    compared within each stratum, so strata with different means do not inflate it.

    `relative`: deviations divided by the cell's median (Schultz 1985, Levene's test for
    relative variation), so it compares spread relative to size, like the coefficient of
    variation; needs every cell's median above zero."""
    cells = [[np.asarray(g, dtype=float) for g in st] for st in strata]
    cells = [st for st in cells if len(st) >= 2 and all(len(g) >= 3 for g in st)]
    name = "pooled relative Brown-Forsythe F" if relative else "pooled Brown-Forsythe F"
    if not cells or len({len(st) for st in cells}) != 1:
        return TestResult(name, math.nan, math.nan)
    if relative and any(np.median(g) <= 0 for st in cells for g in st):
        return TestResult(name, math.nan, math.nan)
    k = len(cells[0])

    def dev(g: np.ndarray) -> np.ndarray:
        m = np.median(g)
        return np.abs(g - m) / m if relative else np.abs(g - m)

    return _anova(name, [np.concatenate([dev(st[i]) for st in cells]) for i in range(k)])


def _anova(name: str, z: list[np.ndarray]) -> TestResult:
    n = np.array([len(v) for v in z], dtype=float)
    big_n, k = n.sum(), len(z)
    zbar = np.array([v.mean() for v in z])
    grand = np.concatenate(z).mean()
    between = float((n * (zbar - grand) ** 2).sum()) / (k - 1)
    within = float(sum(((v - v.mean()) ** 2).sum() for v in z)) / (big_n - k)
    f = between / within if within > 0 else (math.inf if between > 0 else math.nan)
    return TestResult(name, f, f_upper_p(f, k - 1, big_n - k), (k - 1, big_n - k))


def welch_t(a: np.ndarray, b: np.ndarray) -> TestResult:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2:
        return TestResult("Welch t", math.nan, math.nan)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se2 = va + vb
    if se2 == 0:
        return TestResult("Welch t", math.nan, math.nan)
    t = float((a.mean() - b.mean()) / math.sqrt(se2))
    dof = se2 ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return TestResult("Welch t", t, t_two_sided_p(t, dof), (dof,))


def mann_whitney(a: np.ndarray, b: np.ndarray) -> TestResult:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n1, n2 = len(a), len(b)
    if n1 == 0 or n2 == 0:
        return TestResult("Mann-Whitney U", math.nan, math.nan)
    allv = np.concatenate([a, b])
    order = allv.argsort(kind="mergesort")
    ranks = np.empty(len(allv))
    sorted_v = allv[order]
    i = 0
    tie_term = 0.0
    while i < len(allv):
        j = i
        while j + 1 < len(allv) and sorted_v[j + 1] == sorted_v[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        t = j - i + 1
        tie_term += t ** 3 - t
        i = j + 1
    u1 = float(ranks[:n1].sum() - n1 * (n1 + 1) / 2)
    mu = n1 * n2 / 2
    n = n1 + n2
    sigma2 = n1 * n2 / 12 * ((n + 1) - tie_term / (n * (n - 1)))
    if sigma2 <= 0:
        return TestResult("Mann-Whitney U", u1, math.nan)
    z = (u1 - mu - math.copysign(0.5, u1 - mu) * (u1 != mu)) / math.sqrt(sigma2)
    return TestResult("Mann-Whitney U", u1, math.erfc(abs(z) / math.sqrt(2)))


def mean_sd(x: np.ndarray) -> str:
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return "–"
    sd = x.std(ddof=1) if len(x) > 1 else 0.0
    return f"{x.mean():.3f} ± {sd:.3f}"
