"""The breakage laws as Taichi functions vs their numpy twins (breakdem.model), on random input."""

import numpy as np
import pytest

from breakdem import model
from breakdem.breakage.counter_rng import counter_uniform as counter_uniform_twin

pytestmark = pytest.mark.taichi


def _evaluate(law, *columns):
    """Evaluate a one-output @ti.func law element-wise on numpy columns (f64)."""
    import taichi as ti

    n = len(columns[0])
    inputs = [ti.field(ti.f64, n) for _ in columns]
    for f, c in zip(inputs, columns):
        f.from_numpy(np.asarray(c, dtype=np.float64))
    out = ti.field(ti.f64, n)

    @ti.kernel
    def run():
        for i in range(n):
            out[i] = law(*[f[i] for f in ti.static(inputs)])

    run()
    return out.to_numpy()


def f32_math():
    """True where the kernels evaluate log/exp/pow in f32 (Vulkan has no 64-bit ones)."""
    from breakdem.kernels.breakage import transcendentals_in_f32

    return transcendentals_in_f32()


def test_inverse_cdf_matches_model(ti_arch):
    from breakdem.kernels import breakage as kb

    rng = np.random.default_rng(1)
    n = 4000
    p = np.concatenate([rng.random(n - 4), [1e-12, 1e-6, 1 - 1e-6, 0.5]])
    e50 = 10.0 ** rng.uniform(0, 3, n)
    sigma = rng.uniform(0.3, 1.2, n)
    ratio = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(2.0, 20.0, n))   # 0: no truncation
    got = _evaluate(kb.fracture_energy_inverse_cdf, p, e50, sigma, ratio)
    want = model.fracture_energy_inverse_cdf(p, e50, sigma, np.where(ratio > 0, ratio, np.inf))
    # Acklam's quantile has relative error < 1.15e-9 in z; E = E50 exp(σ z) then errs by
    # σ |z| 1.15e-9 ≤ 1.2 · 7.1 · 1.15e-9 < 1e-8 relative (|z| ≤ 7.1 at p = 1e-12); with f32
    # log/exp (Vulkan) the f32 rounding 6e-8 of ln p and of exp(σ z) (|σ z| ≤ 8.5) gives < 2e-6
    np.testing.assert_allclose(got, want, rtol=2e-6 if f32_math() else 1e-8)


def test_median_fracture_energy_matches_model(ti_arch):
    from breakdem.kernels import breakage as kb

    rng = np.random.default_rng(2)
    n = 1000
    d = 10.0 ** rng.uniform(-4, -1, n)
    E_inf, d0, phi = rng.uniform(10, 500, n), rng.uniform(1e-4, 1e-2, n), rng.uniform(0.5, 2.5, n)
    ratio = rng.uniform(0, 1, n)
    got = _evaluate(kb.median_fracture_energy, d, E_inf, d0, phi, model.energy_share(ratio))
    want = model.median_fracture_energy(d, E_inf, d0, phi, stiffness_ratio=ratio)
    # same formula, a few roundings (f32 pow on Vulkan: 1e-7 of the size term)
    np.testing.assert_allclose(got, want, rtol=1e-6 if f32_math() else 1e-13)


def test_damage_matches_model_also_near_one(ti_arch):
    from breakdem.kernels import breakage as kb

    rng = np.random.default_rng(3)
    n = 3000
    r = np.concatenate([rng.random(n // 3), 1.0 - 10.0 ** rng.uniform(-12, -1, n // 3),
                        10.0 ** rng.uniform(-300, -1, n - 2 * (n // 3))])
    gamma = rng.uniform(1.5, 8.1, n)
    tol = np.full(n, model.DAMAGE_TOLERANCE)
    got = _evaluate(kb.damage, r, gamma, tol)
    want = model.damage(r, gamma)
    # The same iteration in the same order: equal to ~1e-12 where the root is simple.  As
    # r → 1 it becomes a near-double root of h, h ≈ ½ h'' (D − D*)², so a rounding ε of h
    # (libm log/pow differ between LLVM and numpy) moves it by ~√(2ε/h''): the two agree
    # only to ~1e-10 relative for 1 − r < 1e-8 (observed: 6e-11 at 1 − r = 5e-12).
    # With f32 logs (Vulkan's have an absolute error up to 2^-21 near 1) h is known to ~1e-6:
    # a simple root moves by ~1e-6 relative, the near-double root (1 − r < 1e-3) by up to
    # √(2 Δh / h'') ~ 1e-3 absolute (observed 2.4e-4).  f64 math: as above.
    f32 = f32_math()
    if f32:
        near_one = 1.0 - r < 1e-3
        # (f32 pow underflows, and lavapipe flushes subnormals: D < 1e-20 may come out 0)
        np.testing.assert_allclose(got[~near_one], want[~near_one], rtol=1e-5, atol=1e-20)
        np.testing.assert_allclose(got[near_one], want[near_one], atol=2e-3)
    else:
        near_one = 1.0 - r < 1e-8
        np.testing.assert_allclose(got[~near_one], want[~near_one], rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(got[near_one], want[near_one], rtol=1e-9)
    assert np.all((got >= 0.0) & (got < 1.0))
    # the root satisfies Eq. 12 itself (not only the twin): D = (p r/(p + 1 − D))^p
    p = 0.4 * gamma
    solved = (got > 1e-30) & ~(f32 & near_one)
    residual = got[solved] - (p[solved] * r[solved] / (p[solved] + 1.0 - got[solved])) ** p[solved]
    assert np.max(np.abs(residual) / got[solved]) < (1e-4 if f32 else 1e-9)


def test_t10_and_surface_loss_match_model(ti_arch):
    from breakdem.kernels import breakage as kb

    rng = np.random.default_rng(4)
    n = 2000
    ek = 10.0 ** rng.uniform(-3, 3, n)
    E = 10.0 ** rng.uniform(-1, 3, n)
    A, b, k = rng.uniform(0.3, 0.75, n), rng.uniform(0.005, 0.2, n), rng.uniform(0.9, 1.0, n)
    got = _evaluate(kb.t10_particle, ek, E, A, b, k)
    want = model.t10_particle(ek, E, A, b, k)
    # series below x = 0.01 (truncation < 1.4e-13 there), 1 − exp(−x) above (cancellation
    # ≤ ε/x = 2.2e-14); with f32 exp on Vulkan 6e-8/x ≤ 6e-6
    np.testing.assert_allclose(got, want, rtol=1e-5 if f32_math() else 3e-13)
    d = 10.0 ** rng.uniform(-4, -1, n)
    kappa = rng.uniform(0, 1e-3, n)
    got = _evaluate(kb.surface_mass_loss, d, ek, kappa)
    np.testing.assert_allclose(got, model.surface_mass_loss(d, ek, kappa), rtol=1e-14)


def test_counter_uniform_kernel_equals_twin_and_is_uniform(ti_arch):
    import taichi as ti

    from breakdem.kernels import breakage as kb

    n = 20000
    out = ti.field(ti.f64, n)

    @ti.kernel
    def run(seed: ti.u32):
        for i in range(n):
            out[i] = kb.counter_uniform(seed, i, i % 3)

    run(123456789)
    ids = np.arange(n)
    twin = counter_uniform_twin(123456789, ids, ids % 3)
    np.testing.assert_array_equal(out.to_numpy(), twin)   # integer hash: bit-identical
    assert np.all((twin > 0) & (twin < 1))
    # uniform: Kolmogorov-Smirnov at the 0.1 % level (a fixed seed: deterministic outcome)
    from scipy.stats import kstest

    assert kstest(twin, "uniform").pvalue > 1e-3
    # a different seed gives different numbers
    assert np.mean(counter_uniform_twin(1, ids, 0) == counter_uniform_twin(2, ids, 0)) < 1e-3


def test_eq21_k_reads_the_table_as_its_twin(ti_arch):
    """The kernels' k (kernels/breakage.py ``eq21_k``) against ``breakdem.model.k_from_table`` on a
    consistent table, across and beyond its range: the same linear interpolation in ln(eEk/E50)
    (f64: 1e-12; f32 log on Vulkan: the f32 rounding 6e-8 of ln, times k's slope in ln, < 1e-6)."""
    import taichi as ti

    from breakdem.kernels import breakage as kb
    from breakdem.kernels.field_group import acquire, release, write

    table = model.k_table(0.9, 5.0, b_prime=0.027)
    assert kb.K_TABLE_NODES == model.t10.K_TABLE_NODES == table[2].size
    M = acquire(kb.BreakageParameters)
    try:
        rows = np.ones((kb.MAX_BREAKAGE_MATERIALS, kb.K_TABLE_NODES))
        rows[3] = table[2]
        write(M, {"k_table": rows})
        M.k_log_ratio_first[3], M.k_log_ratio_step[3] = table[0], table[1]
        rng = np.random.default_rng(7)
        n = 3000
        e50 = 10.0 ** rng.uniform(0, 3, n)
        ratio = np.exp(rng.uniform(table[0] - 2, table[0] + table[1] * 127 + 2, n))
        energy, median = ti.field(ti.f64, n), ti.field(ti.f64, n)
        energy.from_numpy(ratio * e50)
        median.from_numpy(e50)
        out = ti.field(ti.f64, n)

        @ti.kernel
        def run(M: ti.template()):
            for i in range(n):
                out[i] = kb.eq21_k(M, 3, energy[i], median[i])

        run(M)
        want = model.k_from_table(table, ratio * e50, e50)
        np.testing.assert_allclose(out.to_numpy(), want, rtol=1e-6 if f32_math() else 1e-12)
    finally:
        release(M)
