import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from snp_host.model import (
    MODEL_KINDS,
    FitError,
    IsotonicModel,
    OutOfCoverage,
    ProtrusionModel,
    Samples,
    fit_model,
)
from snp_host.model.isotonic import pava

W = np.repeat([20.0, 30.0, 40.0, 50.0, 60.0], 30)


def _line(a, b, sd, seed=0, l_mm=0.0):
    rng = np.random.default_rng(seed)
    return Samples.of(W, a + b * W + rng.normal(0, sd, W.size), l_mm)


def test_linear_recovers_a_known_line():
    m = fit_model("linear", _line(1.5, 0.2, 0.5))
    assert m.a_g == pytest.approx(1.5, abs=0.35)
    assert m.b_g_per_mm == pytest.approx(0.2, abs=0.01)
    assert m.resid_sd_g == pytest.approx(0.5, rel=0.2)
    assert m.invert(9.5) == pytest.approx((9.5 - 1.5) / 0.2, abs=1.5)


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_every_model_refuses_targets_outside_coverage(kind):
    m = fit_model(kind, _line(1.0, 0.2, 0.3))
    lo, hi = m.coverage_g()
    assert 4.0 < lo < 6.0 and 12.0 < hi < 14.0
    for bad in (lo - 0.5, hi + 0.5, float("nan")):
        with pytest.raises(OutOfCoverage):
            m.invert(bad)
    assert 20.0 <= m.invert((lo + hi) / 2) <= 60.0


@pytest.mark.parametrize("kind", MODEL_KINDS)
def test_inverse_then_predict_is_the_identity_inside_coverage(kind):
    m = fit_model(kind, _line(1.0, 0.2, 0.3, seed=3))
    lo, hi = m.coverage_g()
    for t in np.linspace(lo, hi, 9):
        assert m.predict(m.invert(float(t))).mean_g == pytest.approx(t, abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=2, max_size=40))
def test_pava_is_monotone_and_preserves_the_mean(ys):
    y = np.array(ys)
    f = pava(y, np.ones_like(y))
    assert np.all(np.diff(f) >= -1e-9)
    assert f.mean() == pytest.approx(y.mean(), abs=1e-6)


def test_isotonic_follows_a_curve_the_line_misses():
    rng = np.random.default_rng(1)
    m_true = 10 * (1 - np.exp(-W / 25.0))
    s = Samples.of(W, m_true + rng.normal(0, 0.2, W.size))
    iso, lin = fit_model("isotonic", s), fit_model("linear", s)
    knots = np.array([20.0, 30, 40, 50, 60])
    truth = 10 * (1 - np.exp(-knots / 25.0))
    err_iso = np.abs([iso.predict(w).mean_g - t for w, t in zip(knots, truth, strict=True)]).max()
    err_lin = np.abs([lin.predict(w).mean_g - t for w, t in zip(knots, truth, strict=True)]).max()
    assert err_iso < 0.15 < err_lin
    assert all(np.diff(iso.mean_g) > 0)
    assert 0.15 < iso.predict(40.0).sd_g < 0.4


def test_isotonic_flat_stretch_inverts_to_its_centre():
    s = Samples.of([20, 20, 30, 30, 40, 40, 50, 50], [2, 2, 5, 5, 5, 5, 8, 8])
    m = IsotonicModel.fit(s)
    assert m.invert(5.0) == pytest.approx(35.0)


def test_online_update_moves_the_fit_towards_new_data():
    m = fit_model("linear", _line(1.0, 0.2, 0.3))
    before = m.predict(40).mean_g
    for _ in range(150):
        m = m.updated(40.0, before + 2.0)
    # As many new samples as old, at the mean aperture: the refit line passes through the
    # mean of all masses there, halfway to the new data (exactly, so not a strict ">").
    assert m.predict(40).mean_g == pytest.approx(before + 1.0, abs=1e-9)
    assert len(m.samples) == W.size + 150


def test_degenerate_data_is_a_fit_error():
    with pytest.raises(FitError):
        fit_model("linear", Samples.of([40, 40, 40], [1, 2, 3]))
    with pytest.raises(FitError, match="not positive"):
        fit_model("linear", Samples.of([20, 40, 60], [5, 4, 3]))
    with pytest.raises(FitError):
        fit_model("isotonic", Samples.of([20, 40, 60], [5, 4, 3]))


def test_protrusion_feature_transfers_to_an_unseen_material():
    # mass grows with w faster for longer protrusions: slope 0.1 + 0.01 l
    parts = [Samples.of(W, 0.5 + (0.1 + 0.01 * lp) * W + np.random.default_rng(int(lp)).normal(0, 0.2, W.size), lp)
             for lp in (0.0, 10.0, 15.0)]
    s = Samples(np.concatenate([p.aperture_mm for p in parts]), np.concatenate([p.mass_g for p in parts]),
                np.concatenate([p.protrusion_mm for p in parts]))
    m = ProtrusionModel.fit(s)
    assert m.uses_l
    assert m.predict(40.0, protrusion_mm=18.0).mean_g == pytest.approx(0.5 + 0.28 * 40, abs=0.4)
    assert m.invert(8.0, protrusion_mm=18.0) == pytest.approx((8.0 - 0.5) / 0.28, abs=1.5)
    with pytest.raises(OutOfCoverage, match="protrusion"):
        m.invert(8.0, protrusion_mm=40.0)
    single = ProtrusionModel.fit(parts[1])
    assert not single.uses_l and "paper's transfer" in single.describe()
    assert single.predict(40.0, 18.0).mean_g == pytest.approx(single.predict(40.0, 10.0).mean_g)
