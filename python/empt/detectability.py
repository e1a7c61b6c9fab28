"""Detectability: how large a tooth fault a current sensor sees, before a day on the rig.

:func:`detectability` simulates the model healthy and with the fault once (noise-free, started
settled), then for each record length and sensor-noise level adds white Gaussian noise to the
phase currents over ``trials`` seeded draws and runs every detector on the healthy and the
faulty record. For each detector it reports

- ``d_prime``: ``(mean_faulty - mean_healthy) / sqrt((var_healthy + var_faulty) / 2)`` of its
  statistic over the draws, and ``auc``, the empirical probability that a faulty record scores
  above a healthy one (Mann-Whitney);
- ``min_detectable_drop``: the stiffness drop (N/m) at which ``d_prime`` reaches
  ``d_prime_threshold`` (default 3, AUC = Phi(3 / sqrt 2) = 0.983 for Gaussian statistics),
  scaled linearly from the simulated drop: the signature of a small fault is linear in its
  stiffness drop (checked by ``linearity``, the ratio of the half-drop signature norm to half
  the full one, when ``check_linearity=True``).

and for the ideal detector, the one no detector can beat (Neyman-Pearson for a known signal in
white Gaussian noise), the closed form ``d' = ||c - h|| / sigma`` over the three phases of the
window, ``AUC = Phi(d' / sqrt 2)``. It grows as the square root of the record length.

Detectors (names of :data:`DETECTORS`):

``"fi"``
    (5.18): peak-to-peak of the band-limited residual over the mesh amplitudes (thesis).
``"fi_tsa"``
    (5.18) on the time-synchronous average over whole gearbox periods.
``"comb"``
    the fault-order comb statistic in the resonance band against its neighbours' noise.
``"comb_low"``
    the same statistic in the low band ``(f_GF / 2, f_GM - f_GF / 2)``, where most of a
    planetary crack's line energy sits (96 % at 10-90 Hz on the testbed).
``"matched"``
    the model-based matched filter: the simulated cracked-minus-healthy current vector
    (``i_d`` and ``i_q``) on the shaft-angle grid as template (:class:`empt._empt.MatchedFilter`).
    Both components matter: on the testbed the crack's signature in ``i_d`` is four times that
    in ``i_q`` (d' 5.0 against 1.2 at 2e-6 A/sqrt(Hz) over 3.2 s).

Noise is given as an SNR per phase (``noise_snr_db``, relative to the healthy phase current's
mean square) or as a one-sided density (``noise_density``, A/sqrt(Hz)): ``sigma = D sqrt(fs/2)``
per sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, Optional, Sequence, Union

import numpy as np

from . import _empt
from .detect import ResonanceResidual, abc_to_dq, gearbox_period_revs, order_resample
from .errors import InvalidOptionError
from .model import Model, ToothFault
from .run import as_model, simulate

__all__ = ["detectability", "DetectabilityResult", "DETECTORS", "ideal_d_prime", "auc_from_d_prime"]

#: Detectors :func:`detectability` knows.
DETECTORS = ("fi", "fi_tsa", "comb", "comb_low", "matched")


def auc_from_d_prime(d_prime) -> np.ndarray:
    """``Phi(d' / sqrt 2)``: the AUC of two unit-variance Gaussians ``d'`` apart."""
    d = np.asarray(d_prime, dtype=float)
    return 0.5 * (1.0 + np.vectorize(math.erf)(d / 2.0))


def ideal_d_prime(healthy, faulty, sigma: float) -> float:
    """``||faulty - healthy|| / sigma`` over every sample and column: the ideal detector's d'."""
    s = np.asarray(faulty, dtype=float) - np.asarray(healthy, dtype=float)
    return float(np.sqrt(np.sum(s * s)) / sigma)


def _mann_whitney_auc(neg: np.ndarray, pos: np.ndarray) -> float:
    neg, pos = np.asarray(neg, float), np.asarray(pos, float)
    diff = pos[:, None] - neg[None, :]
    return float(np.mean((diff > 0) + 0.5 * (diff == 0)))


def _separation(neg: np.ndarray, pos: np.ndarray) -> float:
    sd = math.sqrt(0.5 * (np.var(neg, ddof=1) + np.var(pos, ddof=1)))
    gap = float(np.mean(pos) - np.mean(neg))
    if sd == 0.0:
        return math.inf if gap > 0 else (0.0 if gap == 0 else -math.inf)
    return gap / sd


@dataclass
class DetectabilityResult:
    """Result of :func:`detectability`; arrays are ``(n_noise, n_durations)``.

    Attributes
    ----------
    durations : ndarray
        Record lengths analysed (s, whole gearbox periods).
    noise : ndarray
        The noise levels as given (dB SNR, or A/sqrt(Hz)); ``noise_kind`` says which.
    sigma : ndarray
        Noise standard deviation per sample and phase (A) at each level.
    d_prime, auc, min_detectable_drop : dict of str -> ndarray
        Per detector, and ``"ideal"`` (closed form).
    stiffness_drop : float
        The simulated fault's stiffness drop (N/m).
    """

    durations: np.ndarray
    noise: np.ndarray
    noise_kind: str
    sigma: np.ndarray
    d_prime: Dict[str, np.ndarray]
    auc: Dict[str, np.ndarray]
    min_detectable_drop: Dict[str, np.ndarray]
    stiffness_drop: float
    d_prime_threshold: float
    trials: int
    fs: float
    period_s: float
    linearity: Optional[float] = None
    statistics: Dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def detectors(self) -> tuple:
        return tuple(k for k in self.d_prime if k != "ideal")

    def table(self) -> str:
        """Plain-text table: d', AUC and the smallest detectable drop per detector."""
        unit = "dB SNR" if self.noise_kind == "snr_db" else "A/sqrt(Hz)"
        lines = [f"{'detector':>9} {'noise':>12} {'T (s)':>7} {'d_prime':>9} {'AUC':>6} {'min drop (N/m)':>15}"]
        for name in ("ideal",) + self.detectors:
            for i, nz in enumerate(self.noise):
                for j, t in enumerate(self.durations):
                    lines.append(f"{name:>9} {nz:>8.4g} {unit if i == 0 and j == 0 else '':<3} {t:>7.3g} "
                                 f"{self.d_prime[name][i, j]:>9.3g} {self.auc[name][i, j]:>6.3f} "
                                 f"{self.min_detectable_drop[name][i, j]:>15.3g}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def plot(self, fig=None):
        """d' against record length per detector and noise level, and the smallest detectable drop."""
        from .plotting.detectability import plot_detectability

        return plot_detectability(self, fig=fig)


def _faults(fault) -> list:
    if isinstance(fault, ToothFault):
        return [fault]
    if isinstance(fault, Iterable) and not isinstance(fault, (str, bytes)):
        out = list(fault)
        if out and all(isinstance(f, ToothFault) for f in out):
            return out
    raise InvalidOptionError("fault must be an empt.ToothFault or a list of them",
                             field="fault", value=repr(fault), allowed="ToothFault")


def _drop_size(f: ToothFault) -> float:
    d = f.stiffness_drop
    return float(max(d)) if isinstance(d, (tuple, list)) else float(d)


def _positive_list(name: str, values) -> np.ndarray:
    a = np.atleast_1d(np.asarray(values, dtype=float))
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise InvalidOptionError(f"{name} must be finite numbers", field=name, value=repr(values),
                                 allowed="finite")
    return a


def detectability(
    model: Union[Model, Any],
    fault: Union[ToothFault, Sequence[ToothFault]],
    *,
    noise_snr_db: Optional[Sequence[float]] = None,
    noise_density: Optional[Sequence[float]] = None,
    durations: Sequence[float] = (1.0, 4.0),
    fs: float = 20_000.0,
    detectors: Sequence[str] = DETECTORS,
    trials: int = 30,
    seed: int = 0,
    machine: str = "generator",
    pole_pairs: int = 2,
    band_hz: Sequence[float] = (400.0, 500.0),
    machine_harmonics: Sequence[float] = (),
    d_prime_threshold: float = 3.0,
    check_linearity: bool = False,
    progress: bool = False,
) -> DetectabilityResult:
    """d' and AUC of each detector against sensor noise and record length, and the smallest
    detectable stiffness drop.

    Parameters
    ----------
    model : Model, dict or scenario path
        The healthy power-train.
    fault : ToothFault or list of ToothFault
        The fault to detect; its stage sets the mesh and fault frequencies and the period.
    noise_snr_db, noise_density : sequence of float
        Sensor noise per phase: SNR (dB, relative to the healthy phase's mean square) or a
        one-sided density (A/sqrt(Hz)). Exactly one. Default ``noise_snr_db=(60,)``.
    durations : sequence of float
        Record lengths (s); each is cut to whole periods of the faulty stage
        (``operating_point()["<stage>.period_s"]``). One simulation of the longest is reused.
    fs : float
        Sample rate of the simulated record (Hz).
    detectors : sequence of str
        Among :data:`DETECTORS`.
    trials : int
        Noise draws per case (>= 5); each draw gives one healthy and one faulty record.
    machine, pole_pairs : str, int
        The PMSM whose current is measured.
    band_hz, machine_harmonics
        Settings of the resonance-residual pipeline (see :func:`empt.resonance_residual`).
    d_prime_threshold : float
        d' at which a fault counts as detectable (default 3).
    check_linearity : bool
        Simulate half the drop as well and report the signature's linearity.
    progress : bool
        Print one line per case on stderr.
    """
    import sys

    if (noise_snr_db is None) == (noise_density is None):
        if noise_snr_db is None:
            noise_snr_db = (60.0,)
        else:
            raise InvalidOptionError("give noise_snr_db or noise_density, not both", field="noise_snr_db",
                                     value=repr(noise_snr_db), allowed="one of the two")
    noise_kind = "snr_db" if noise_snr_db is not None else "density"
    noise = _positive_list(noise_kind, noise_snr_db if noise_snr_db is not None else noise_density)
    if noise_kind == "density" and np.any(noise <= 0):
        raise InvalidOptionError("noise_density must be > 0 A/sqrt(Hz)", field="noise_density",
                                 value=repr(noise_density), allowed="> 0")
    durs = _positive_list("durations", durations)
    if np.any(durs <= 0):
        raise InvalidOptionError("durations must be > 0 s", field="durations", value=repr(durations), allowed="> 0")
    unknown = [d for d in detectors if d not in DETECTORS]
    if unknown or not detectors:
        raise InvalidOptionError(f"unknown detector(s) {unknown}; allowed: {', '.join(DETECTORS)}",
                                 field="detectors", value=repr(detectors), allowed=", ".join(DETECTORS))
    if not (isinstance(trials, int) and trials >= 5):
        raise InvalidOptionError("trials must be an integer >= 5", field="trials", value=repr(trials),
                                 allowed="integer >= 5")
    if not (d_prime_threshold > 0):
        raise InvalidOptionError("d_prime_threshold must be > 0", field="d_prime_threshold",
                                 value=repr(d_prime_threshold), allowed="> 0")

    healthy_model = as_model(model)
    faults = _faults(fault)
    faulty_model = healthy_model.with_faults(faults)
    drop = _drop_size(faults[0])
    stage = faults[0].component
    op = healthy_model.operating_point
    try:
        mesh_hz = op[f"{stage}.mesh_frequency_hz"]
        fault_hz = op[f"{stage}.fault_frequency_hz"]
        period_s = op[f"{stage}.period_s"]
        shaft_hz = abs(op[f"{machine}.speed_rpm"]) / 60.0
    except KeyError as e:
        raise InvalidOptionError(f"the model's operating point has no {e.args[0]!r}", field="machine",
                                 value=machine, allowed="a PMSM and a geared stage of the model") from None
    period_revs = gearbox_period_revs(op, stage, machine)
    n_periods = np.floor(durs / period_s + 1e-9).astype(int)
    if np.any(n_periods < 1):
        raise InvalidOptionError(f"durations must hold at least one period of {stage} ({period_s:.4g} s)",
                                 field="durations", value=repr(durations), allowed=f">= {period_s:.4g} s")
    durs = n_periods * period_s

    channels = [f"{machine}.i_abc", f"{machine}.theta"]
    # the pipelines get a few extra samples so that the window's last revolution is inside
    extra = int(math.ceil(0.05 * fs / shaft_hz)) + 4
    t_sim = float(durs.max()) + (extra + 2) / fs
    runs = {label: simulate(m, t_sim, fs, channels=channels)
            for label, m in (("healthy", healthy_model), ("faulty", faulty_model))}
    h_abc, c_abc = runs["healthy"][channels[0]], runs["faulty"][channels[0]]
    theta = runs["healthy"][channels[1]]
    theta_c = runs["faulty"][channels[1]]
    linearity = None
    if check_linearity:
        half = [ToothFault(stage=f.stage, gear=f.gear, tooth=f.tooth, planet=f.planet,
                           stiffness_drop=(tuple(0.5 * x for x in f.stiffness_drop)
                                           if isinstance(f.stiffness_drop, (tuple, list))
                                           else 0.5 * f.stiffness_drop)) for f in faults]
        h2 = simulate(healthy_model.with_faults(half), t_sim, fs, channels=channels)[channels[0]]
        linearity = float(np.linalg.norm(h2 - h_abc) / (0.5 * np.linalg.norm(c_abc - h_abc)))

    if noise_kind == "snr_db":
        p_phase = float(np.mean(h_abc[:, 0] ** 2))
        sigma = np.sqrt(p_phase / 10.0 ** (noise / 10.0))
    else:
        sigma = noise * math.sqrt(fs / 2.0)

    settings = dict(mesh_frequency_hz=mesh_hz, fault_frequency_hz=fault_hz, band_hz=band_hz,
                    machine_harmonics=machine_harmonics, pole_pairs=pole_pairs, period_revs=period_revs)
    pipe = ResonanceResidual(fs, **settings)
    pipe_low = ResonanceResidual(fs, comb_band_hz=(0.5 * fault_hz, mesh_hz - 0.5 * fault_hz), **settings)
    names = ["ideal"] + list(detectors)
    shape = (noise.size, durs.size)
    dp = {k: np.full(shape, np.nan) for k in names}
    auc = {k: np.full(shape, np.nan) for k in names}
    stats: Dict[str, Any] = {}
    rng_root = np.random.SeedSequence(seed)
    for j, (t_len, n_per) in enumerate(zip(durs, n_periods)):
        n_exact = int(round(t_len * fs))
        n = n_exact + extra
        h, c = h_abc[:n], c_abc[:n]
        th, thc = theta[:n], theta_c[:n]
        n_revs = int(round(n_per * period_revs))
        mf = grid = None
        if "matched" in detectors:
            _, _, grid = order_resample(th, th, fs, n_revs=n_revs)
            p_rev = int(grid["samples_per_rev"])
            mf = _empt.MatchedFilter(_dq_on_grid(h, th, fs, pole_pairs, p_rev, n_revs),
                                     _dq_on_grid(c, thc, fs, pole_pairs, p_rev, n_revs), segments=2)
        for i, sig in enumerate(sigma):
            dp["ideal"][i, j] = ideal_d_prime(h[:n_exact], c[:n_exact], sig)
            auc["ideal"][i, j] = auc_from_d_prime(dp["ideal"][i, j] / 1.0)
            values = {k: ([], []) for k in detectors}
            streams = rng_root.spawn(trials)
            for s in streams:
                rng = np.random.default_rng(s)
                for lab, (x, ang) in enumerate(((h, th), (c, thc))):
                    y = x + sig * rng.standard_normal(x.shape)
                    if any(k in detectors for k in ("fi", "fi_tsa", "comb")):
                        r = pipe(y, ang)
                        if "fi" in detectors:
                            values["fi"][lab].append(r.fi)
                        if "fi_tsa" in detectors:
                            values["fi_tsa"][lab].append(r.fi_tsa)
                        if "comb" in detectors:
                            values["comb"][lab].append(r.comb_statistic)
                    if "comb_low" in detectors:
                        values["comb_low"][lab].append(pipe_low(y, ang).comb_statistic)
                    if mf is not None:
                        yg = _dq_on_grid(y, ang, fs, pole_pairs, p_rev, n_revs)
                        values["matched"][lab].append(mf.apply(yg)[1])
            for k, (neg, pos) in values.items():
                dp[k][i, j] = _separation(np.array(neg), np.array(pos))
                auc[k][i, j] = _mann_whitney_auc(np.array(neg), np.array(pos))
                stats[(k, i, j)] = (np.array(neg), np.array(pos))
            if progress:
                print(f"detectability: T = {t_len:.3g} s, sigma = {sig:.3g} A: "
                      + ", ".join(f"{k} d'={dp[k][i, j]:.3g}" for k in names), file=sys.stderr)
    mdd = {k: np.where(v > 0, drop * d_prime_threshold / np.where(v > 0, v, 1.0), np.inf) for k, v in dp.items()}
    return DetectabilityResult(durations=durs, noise=noise, noise_kind=noise_kind, sigma=np.asarray(sigma),
                               d_prime=dp, auc=auc, min_detectable_drop=mdd, stiffness_drop=drop,
                               d_prime_threshold=float(d_prime_threshold), trials=trials, fs=float(fs),
                               period_s=float(period_s), linearity=linearity, statistics=stats)


def _dq_on_grid(abc, angle, fs, pole_pairs, samples_per_rev, n_revs) -> np.ndarray:
    """``[i_d, i_q]`` on the shaft-angle grid, concatenated: the matched filter's record."""
    dq = abc_to_dq(abc, pole_pairs * angle)
    parts = [order_resample(np.ascontiguousarray(dq[:, k]), angle, fs, samples_per_rev=samples_per_rev,
                            n_revs=n_revs)[1] for k in (0, 1)]
    return np.ascontiguousarray(np.concatenate(parts))
