"""Fast orthogonal search: exact recovery of a sparse polynomial, stopping, estimator behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from force_testdata import small_feature_config, synthetic_recording
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from myocollab.force.config import FOSConfig
from myocollab.force.fos import CandidateSet, FOSEstimator, fast_orthogonal_search


def _gram(p: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    n = p.shape[0]
    return p.T @ p / n, p.T @ y / n, float(y @ y / n)


def test_fos_recovers_known_sparse_polynomial_exactly() -> None:
    rng = np.random.default_rng(3)
    n = 2000
    z = rng.standard_normal((n, 3))  # two "EMG" signals and one "angle"
    cands = CandidateSet.build(["e1", "e2", "theta"], FOSConfig(lags=(0, 1), products=True))
    p = cands.matrix(z)
    truth = {"1": 2.0, "e1[t]": 3.0, "theta[t]*e2[t-1]": -0.5, "e1[t]*theta[t]": 1.25}
    y = sum(c * p[:, cands.names.index(name)] for name, c in truth.items())
    gram, cross, ysq = _gram(p, y)
    res, prefix = fast_orthogonal_search(gram, cross, ysq, max_terms=20, min_reduction=1e-10, first=0)
    got = {cands.names[i]: c for i, c in zip(res.selected, res.coef, strict=True)}
    assert set(got) == set(truth)
    for name, c in truth.items():
        assert got[name] == pytest.approx(c, abs=1e-9)
    assert res.mse_path[-1] == pytest.approx(0.0, abs=1e-12)
    # the greedy path's residuals decrease and the prefix coefficients solve the sub-problem
    assert np.all(np.diff(res.mse_path) <= 1e-12)
    sel2 = res.selected[:2]
    ls, *_ = np.linalg.lstsq(p[:, sel2], y, rcond=None)
    np.testing.assert_allclose(prefix[1], ls, atol=1e-9)


def test_fos_stops_at_threshold_and_max_terms() -> None:
    rng = np.random.default_rng(4)
    p = np.column_stack([np.ones(500), rng.standard_normal((500, 5))])
    y = 1.0 + 2.0 * p[:, 1] + 0.01 * p[:, 2]
    gram, cross, ysq = _gram(p, y)
    res, _ = fast_orthogonal_search(gram, cross, ysq, max_terms=10, min_reduction=1e-2, first=0)
    assert list(res.selected) == [0, 1]  # the 0.01 term reduces MSE by ~1e-4 < 1e-2
    res2, _ = fast_orthogonal_search(gram, cross, ysq, max_terms=2, min_reduction=0.0, first=0)
    assert len(res2.selected) == 2


def test_fos_skips_collinear_candidates() -> None:
    rng = np.random.default_rng(5)
    x = rng.standard_normal(300)
    p = np.column_stack([np.ones(300), x, 2.0 * x, rng.standard_normal(300)])
    y = 3.0 * x
    gram, cross, ysq = _gram(p, y)
    res, _ = fast_orthogonal_search(gram, cross, ysq, max_terms=4, min_reduction=0.0, first=0)
    assert not ({1, 2} <= set(res.selected.tolist()))
    assert np.all(np.isfinite(res.coef))


def test_candidate_names_include_emg_angle_cross_terms() -> None:
    cands = CandidateSet.build(["emg1", "elbow"], FOSConfig(lags=(0, 2)))
    assert "emg1[t]*elbow[t]" in cands.names
    assert "elbow[t]*emg1[t-2]" in cands.names
    assert cands.names[0] == "1"
    # 4 base terms -> 1 + 4 + 10 candidates
    assert len(cands.names) == 15


def test_fos_estimator_fits_and_lists_terms() -> None:
    rec = synthetic_recording(12, 0)
    est = FOSEstimator(max_terms=10, feature_config=small_feature_config()).fit([rec])
    terms = est.terms()
    assert set(terms) == {"fx", "fy", "fz"}
    assert all(1 <= len(v) <= 10 and v[0][0] == "1" for v in terms.values())
    pred = est.predict(synthetic_recording(5, 1))
    assert pred.force.shape == (500, 3) and np.all(np.isfinite(pred.force))


def test_fos_config_validation_names_field() -> None:
    with pytest.raises(ValueError, match="lags"):
        FOSConfig(lags=(0, 0))
    with pytest.raises(ValueError, match="max_terms"):
        FOSConfig(max_terms=0)


def test_ridge_is_least_squares_on_the_candidates_and_streams_like_batch(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from force_testdata import small_feature_config, synthetic_recording

    from myocollab.force import load_model, make_estimator
    from myocollab.force.streaming import StreamingForceEstimator

    rec = synthetic_recording(8, 0, n_angles=4)
    est = make_estimator("ridge", feature_config=small_feature_config(), alphas=(0.0,))
    data = est._prepare([rec])
    est._fit_prepared(data, checkpoint_dir=None, resume=False, progress=False)
    assert est.fit_info_["n_candidates"] == 1 + 30 + 30 * 31 // 2  # (6 EMG + 4 angles) x 3 lags
    p = np.concatenate([est.candidates_.matrix(np.concatenate([e, a], axis=1)) for e, a, _ in data.train])
    y = np.concatenate([f for _, _, f in data.train])
    ls = np.linalg.lstsq(p, y, rcond=None)[0]
    fit = np.stack(est.coef_, axis=1)
    # the normal equations' solution fits as well as least squares (collinear candidates: up to rounding)
    mse_fit, mse_ls = np.mean((p @ fit - y) ** 2, axis=0), np.mean((p @ ls - y) ** 2, axis=0)
    np.testing.assert_allclose(mse_fit, mse_ls, atol=1e-3)
    assert np.all(mse_fit < 0.5 * np.var(y, axis=0))
    # alpha is chosen per axis on validation data; large alphas shrink towards the mean
    est2 = make_estimator("ridge", feature_config=small_feature_config(), alphas=(1e-4, 1e6)).fit([rec])
    scores = est2.fit_info_["val_mse_by_alpha"]
    for k, alpha in enumerate(est2.fit_info_["alpha"]):  # per axis the alpha with the lower validation MSE
        assert scores[f"{alpha:g}"][k] == min(v[k] for v in scores.values())
    test = synthetic_recording(2.0, 5, n_angles=4)
    s = StreamingForceEstimator(est2)
    np.testing.assert_allclose(s.update_all(test.emg, test.angles), est2.predict(test).force, atol=1e-9)
    back = load_model(est2.save(tmp_path / "r"))
    np.testing.assert_array_equal(back.predict(test).force, est2.predict(test).force)
    with pytest.raises(ValueError, match="alphas"):
        make_estimator("ridge", alphas=(-1.0,))


def test_quadratic_form_by_hand() -> None:
    """Two signals at lags (0, 1): 4 base terms b = (s0[t], s1[t], s0[t-1], s1[t-1])."""
    cands = CandidateSet.build(["e", "theta"], FOSConfig(lags=(0, 1)))
    names = ["1", "e[t]", "theta[t-1]", "e[t]*theta[t]", "theta[t-1]*theta[t-1]"]
    sel = [cands.names.index(n) for n in names]
    form = cands.quadratic_form([sel], [np.array([2.0, 3.0, -1.0, 0.5, 4.0])])
    z = np.array([[9.0, 7.0], [1.5, -2.0]])  # oldest first: s[t-1] = (9, 7), s[t] = (1.5, -2)
    want = 2.0 + 3.0 * 1.5 - 1.0 * 7.0 + 0.5 * 1.5 * -2.0 + 4.0 * 7.0 * 7.0
    np.testing.assert_allclose(form.step(z), [want], rtol=1e-15)
    np.testing.assert_allclose(cands.evaluate_step(z, sel) @ [2.0, 3.0, -1.0, 0.5, 4.0], want, rtol=1e-15)
    bad = CandidateSet(cands.base, [*cands.terms, (0, 1, 2)], [*cands.names, "cubic"])
    with pytest.raises(ValueError, match="'cubic' is of degree 3"):
        bad.quadratic_form([[len(bad.terms) - 1]], [np.ones(1)])


_FITTED: dict[str, object] = {}


def _fitted_poly(name: str):  # type: ignore[no-untyped-def]
    from myocollab.force import make_estimator

    if name not in _FITTED:
        hp = {"max_terms": 12} if name == "fos" else {}
        _FITTED[name] = make_estimator(name, feature_config=small_feature_config(), **hp).fit(
            [synthetic_recording(6, 0, n_angles=4)]
        )
    return _FITTED[name]


@pytest.mark.parametrize("name", ["fos", "ridge"])
def test_fast_step_equals_the_candidate_by_candidate_step_at_every_step(name: str) -> None:
    est = _fitted_poly(name)
    _, e, a = est.normalised_inputs(synthetic_recording(1.5, 7, n_angles=4))
    h = est.history_len
    e = np.concatenate([np.repeat(e[:1], h - 1, axis=0), e])  # edge-padded as the stream is
    a = np.concatenate([np.repeat(a[:1], h - 1, axis=0), a])
    fast = np.stack([est.step_normalised(e[t - h + 1 : t + 1], a[t - h + 1 : t + 1], None)[0] for t in range(h - 1, len(e))])
    slow = np.stack([est.step_by_candidate(e[t - h + 1 : t + 1], a[t - h + 1 : t + 1], None)[0] for t in range(h - 1, len(e))])
    assert fast.shape == slow.shape and np.max(np.abs(slow)) > 0.1
    np.testing.assert_allclose(fast, slow, atol=1e-10, rtol=0)
    np.testing.assert_allclose(fast, est._predict_normalised(e[h - 1 :], a[h - 1 :]), atol=1e-10, rtol=0)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(["fos", "ridge"]), cuts=st.lists(st.integers(min_value=0, max_value=600), max_size=10))
def test_fos_and_ridge_stream_like_batch_for_any_chunking(name: str, cuts: list[int]) -> None:
    from myocollab.force.streaming import StreamingForceEstimator

    est = _fitted_poly(name)
    rec = synthetic_recording(1.5, 8, n_angles=4)
    assert rec.angles is not None
    s = StreamingForceEstimator(est)
    bounds = [0, *sorted(set(c for c in cuts if 0 < c < rec.n_samples)), rec.n_samples]
    out = np.concatenate([s.update_all(rec.emg[i:j], rec.angles[i:j]) for i, j in zip(bounds[:-1], bounds[1:], strict=True)])
    np.testing.assert_allclose(out, est.predict(rec).force, atol=1e-9, rtol=0)


def test_step_form_follows_a_refit_and_a_load(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The cached step form is rebuilt when the coefficients are replaced (fit, load), never stale."""
    from myocollab.force import load_model

    est = _fitted_poly("ridge")
    rec = synthetic_recording(1.0, 3, n_angles=4)
    _, e, a = est.normalised_inputs(rec)
    h = est.history_len
    before, _ = est.step_normalised(e[:h], a[:h], None)
    back = load_model(est.save(tmp_path / "r"))
    np.testing.assert_allclose(back.step_normalised(e[:h], a[:h], None)[0], before, atol=1e-12, rtol=0)
    back.fit([synthetic_recording(6, 11, n_angles=4)])
    ref, _ = back.step_by_candidate(e[:h], a[:h], None)
    assert np.max(np.abs(ref - before)) > 1e-6
    np.testing.assert_allclose(back.step_normalised(e[:h], a[:h], None)[0], ref, atol=1e-10, rtol=0)
