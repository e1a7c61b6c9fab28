"""empt.detectability: d' and AUC against closed forms and a Monte Carlo of the same statistic."""
import math

import numpy as np
import pytest

import empt
from empt.detectability import _mann_whitney_auc, auc_from_d_prime, ideal_d_prime

CRACK = empt.ToothFault(stage=2, gear="annulus", stiffness_drop=2e7)


def test_auc_of_two_gaussians_closed_form():
    # AUC = Phi(d'/sqrt 2): 0.5 at d' = 0; Phi(1) = 0.841345 at d' = sqrt 2
    assert auc_from_d_prime(0.0) == pytest.approx(0.5, abs=1e-15)
    assert auc_from_d_prime(math.sqrt(2.0)) == pytest.approx(0.8413447460685429, rel=1e-12)
    # empirical AUC of two large Gaussian samples d' = 1 apart: Phi(1/sqrt 2) = 0.760250
    rng = np.random.default_rng(3)
    neg, pos = rng.standard_normal(4000), 1.0 + rng.standard_normal(4000)
    assert _mann_whitney_auc(neg, pos) == pytest.approx(0.7602499389065233, abs=0.015)


def test_ideal_d_prime_is_the_signature_norm_over_sigma():
    h = np.zeros((100, 3))
    c = h.copy()
    c[:, 0] = 0.3  # ||s|| = 0.3 sqrt(100) = 3
    assert ideal_d_prime(h, c, 1.5) == pytest.approx(2.0, rel=1e-15)


@pytest.fixture(scope="module")
def study():
    # a noise level where the matched filter's d' is of order 1-3 at 0.8 and 3.2 s
    return empt.detectability(empt.testbed("I"), CRACK, noise_density=[2e-6], durations=(0.8, 3.2),
                              fs=10_000.0, detectors=("fi", "matched"), trials=60, seed=5)


def test_ideal_d_prime_grows_as_the_square_root_of_length(study):
    # a periodic signature over whole carrier revolutions: ||s||^2 proportional to T
    d = study.d_prime["ideal"][0]
    assert study.durations[1] / study.durations[0] == pytest.approx(4.0)
    assert d[1] / d[0] == pytest.approx(2.0, rel=0.02)


def test_matched_filter_d_prime_predicts_its_auc(study):
    # the statistic is Gaussian with unit variance: the measured AUC is Phi(d'/sqrt 2) of the
    # measured d' (binomial spread of an AUC over 60 x 60 pairs: ~0.04)
    for j in range(2):
        d = study.d_prime["matched"][0, j]
        assert study.auc["matched"][0, j] == pytest.approx(float(auc_from_d_prime(d)), abs=0.06)
    # the healthy statistic is N(0, 1) under noise alone: mean 0 +- 3 sd/sqrt(60); its spread is
    # 1 within the 9 % sampling error of an sd over 60 draws, plus the 5-15 % the per-bin noise
    # estimate and the resampler's interpolation add (measured: 1.05 on white noise without
    # resampling, 1.10 with it, over 200 draws)
    for j in range(2):
        neg, _ = study.statistics[("matched", 0, j)]
        assert abs(np.mean(neg)) < 3 * 1.2 / math.sqrt(60) and 0.8 < np.std(neg, ddof=1) < 1.35


def test_matched_filter_reaches_the_ideal_separation(study):
    # template and record carry i_d and i_q, where all of the signature is (the zero sequence of
    # a star-connected machine carries none): d' ~ the closed form, within the Monte Carlo
    # spread of a d' over 60 draws (~ 8 %) and the resampling's interpolation
    assert study.d_prime["matched"] == pytest.approx(study.d_prime["ideal"], rel=0.2)


def test_no_detector_beats_the_ideal_one(study):
    # the q current on the angle grid carries part of the three phases' information only
    for k in study.detectors:
        assert np.all(study.d_prime[k] <= study.d_prime["ideal"] * 1.25 + 0.5), k
    # the smallest detectable drop scales the simulated drop by d'_threshold / d'
    mdd = study.min_detectable_drop["ideal"]
    assert mdd == pytest.approx(2e7 * 3.0 / study.d_prime["ideal"], rel=1e-12)


def test_bad_arguments_are_typed():
    with pytest.raises(empt.errors.InvalidOptionError):
        empt.detectability(empt.testbed("I"), CRACK, noise_snr_db=[60], noise_density=[1e-4])
    with pytest.raises(empt.errors.InvalidOptionError):
        empt.detectability(empt.testbed("I"), CRACK, detectors=("psychic",))
    with pytest.raises(empt.errors.InvalidOptionError):
        empt.detectability(empt.testbed("I"), CRACK, durations=(0.1,))
