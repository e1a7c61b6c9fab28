//! The resonance-residual pipeline of Fig 5.13 and its fault indicator (5.18).
//!
//! 1. abc -> dq at the electrical angle `pole_pairs x theta_m` (or dq given directly);
//! 2. one current component (`q` by default) resampled to the shaft angle ([`super::order`]);
//! 3. real FFT over the `R` whole revolutions: bin `k` is shaft order `k/R`, shown in Hz at the
//!    nominal speed (`order x f_nom`, `f_nom` the record's mean speed unless given);
//! 4. bins within `+-zero_width` of every mesh harmonic below Nyquist and of the listed machine
//!    harmonics (orders of `f_e` as seen in the dq spectrum, i.e. shaft order `h x pole_pairs`)
//!    set to zero;
//! 5. brick-wall band-pass `[lo, hi]` Hz (at the nominal speed);
//! 6. inverse FFT -> residual `r(theta)`, also mapped back to the time samples;
//! 7. `FI = PP(r) / sum_{i=1..n_mesh} A_GM,i` (5.18), with the existing-method indicator
//!    `A(f_GF) / sum A_GM,i` from the unfiltered dq spectrum beside it.
//!
//! Line amplitudes (`A_GM,i`, the fault line, the sidebands) are the root-sum-square of the 0-pk
//! amplitudes over `+-zero_width` bins around the line: equal to the peak for a line on a bin,
//! and by Parseval close to the tone's amplitude when a little speed error spreads it.
//!
//! The pipeline holds its FFT plans (cached per length) and work buffers: plan once, run many
//! records of the same shape without re-planning.

use crate::error::{EmptError, SignalError};
use crate::signal::order::{angle_from_encoder_counts, angle_to_time, OrderResampler};
use crate::signal::order::{for_grid_chunks, lagrange4, start_index, time_of_angle};
use crate::signal::park::park_component;
use crate::signal::spectrum::amplitudes_into;
use crate::signal::{check_finite, check_len, check_positive, invalid};
use realfft::num_complex::Complex64;
use realfft::RealFftPlanner;

/// Which current signal is analysed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// `i_q`: torque-producing; the torsional vibration modulates it most (default).
    Q,
    /// `i_d`.
    D,
    /// `|i_dq| = sqrt(i_d^2 + i_q^2)`, the current-vector magnitude.
    Magnitude,
}

impl Component {
    /// `"q"`, `"d"` or `"magnitude"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Component::Q => "q",
            Component::D => "d",
            Component::Magnitude => "magnitude",
        }
    }
}

/// The current as measured: three phases, or already in dq.
#[derive(Debug, Clone, Copy)]
pub enum Current<'a> {
    Abc { a: &'a [f64], b: &'a [f64], c: &'a [f64] },
    Dq { d: &'a [f64], q: &'a [f64] },
}

/// A frequency at the nominal speed, or a shaft order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Line {
    Hz(f64),
    Order(f64),
}

/// The pass band of step 5, Hz at the nominal speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    Hz {
        lo: f64,
        hi: f64,
    },
    /// Centred on a mode (e.g. `f_N` of (5.9)) with a half-width.
    Centered {
        center_hz: f64,
        half_width_hz: f64,
    },
}

impl Band {
    /// `(lo, hi)` in Hz.
    #[must_use]
    pub fn edges(self) -> (f64, f64) {
        match self {
            Band::Hz { lo, hi } => (lo, hi),
            Band::Centered { center_hz, half_width_hz } => (center_hz - half_width_hz, center_hz + half_width_hz),
        }
    }
}

/// Pipeline settings. [`ResidualConfig::new`] gives the thesis's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualConfig {
    /// Sample rate, Hz.
    pub fs: f64,
    /// Pole pairs of the machine whose current is analysed (electrical = pp x mechanical).
    pub pole_pairs: u32,
    pub component: Component,
    /// Mesh frequency (Hz at nominal speed) or mesh order of the measured shaft.
    pub mesh: Line,
    /// Fault frequency `f_GF` (for the existing indicator and the sidebands), optional.
    pub fault: Option<Line>,
    /// Default 400-500 Hz (thesis §5.2.3).
    pub band: Band,
    /// Machine harmonics, orders of `f_e` in the dq spectrum.
    pub machine_harmonics: Vec<f64>,
    /// Mesh harmonics counted in `sum A_GM,i` (default 3).
    pub n_mesh_harmonics: usize,
    /// Half-width (bins) of the zeroed window and of line-amplitude windows (default 1).
    pub zero_width: usize,
    /// Angle-grid density; default see [`OrderResampler::plan_grid`].
    pub samples_per_rev: Option<usize>,
    /// Revolutions analysed; default all whole revolutions.
    pub n_revs: Option<usize>,
    /// Speed (rev/s) used to convert Hz <-> orders; default the record's mean speed.
    pub nominal_speed_hz: Option<f64>,
    /// Sidebands `+-1..n` of `f_GF` reported around each mesh harmonic and the band centre.
    pub n_sidebands: usize,
    /// Also map the residual back to the time samples (default true; the Python layer maps
    /// lazily, on first access, with [`crate::signal::order::angle_to_time`]).
    pub map_to_time: bool,
}

impl ResidualConfig {
    /// Defaults: q current, 2 pole pairs, 400-500 Hz, 3 mesh harmonics, +-1 bin, 3 sidebands.
    #[must_use]
    pub fn new(fs: f64, mesh: Line) -> Self {
        Self {
            fs,
            pole_pairs: 2,
            component: Component::Q,
            mesh,
            fault: None,
            band: Band::Hz { lo: 400.0, hi: 500.0 },
            machine_harmonics: Vec::new(),
            n_mesh_harmonics: 3,
            zero_width: 1,
            samples_per_rev: None,
            n_revs: None,
            nominal_speed_hz: None,
            n_sidebands: 3,
            map_to_time: true,
        }
    }

    /// Checks that do not depend on the record.
    ///
    /// # Errors
    /// `InvalidParameter` naming the field.
    pub fn validate(&self) -> Result<(), SignalError> {
        check_positive("fs", self.fs)?;
        if self.pole_pairs == 0 {
            return Err(invalid("pole_pairs", 0.0, ">= 1"));
        }
        match self.mesh {
            Line::Hz(v) => check_positive("mesh_frequency_hz", v).map(|_| ())?,
            Line::Order(v) => check_positive("mesh_order", v).map(|_| ())?,
        }
        match self.fault {
            Some(Line::Hz(v)) => check_positive("fault_frequency_hz", v).map(|_| ())?,
            Some(Line::Order(v)) => check_positive("fault_order", v).map(|_| ())?,
            None => {}
        }
        let (lo, hi) = self.band.edges();
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return Err(invalid("band_hz", if lo.is_finite() && lo >= 0.0 { hi } else { lo }, "finite 0 <= lo < hi"));
        }
        for &h in &self.machine_harmonics {
            check_positive("machine_harmonics", h)?;
        }
        if self.n_mesh_harmonics == 0 {
            return Err(invalid("n_mesh_harmonics", 0.0, ">= 1"));
        }
        if let Some(v) = self.nominal_speed_hz {
            check_positive("nominal_speed_hz", v)?;
        }
        Ok(())
    }
}

/// Every value the run used, so that a result can be reproduced.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualParams {
    pub fs: f64,
    pub pole_pairs: u32,
    pub component: Component,
    pub mesh_order: f64,
    pub mesh_frequency_hz: f64,
    pub fault_order: Option<f64>,
    pub fault_frequency_hz: Option<f64>,
    pub band_hz: (f64, f64),
    pub machine_harmonics: Vec<f64>,
    pub n_mesh_harmonics: usize,
    pub zero_width: usize,
    pub samples_per_rev: usize,
    pub n_revs: usize,
    pub n_resampled: usize,
    pub nominal_speed_hz: f64,
    pub mean_speed_hz: f64,
    pub min_speed_hz: f64,
    pub max_speed_hz: f64,
    pub anti_alias_hz: Option<f64>,
    pub n_sidebands: usize,
    /// Mesh harmonics whose bins were zeroed (all below the grid Nyquist).
    pub n_mesh_zeroed: usize,
}

/// Output of one run.
#[derive(Debug, Clone)]
pub struct ResidualResult {
    /// Shaft order of each bin, `k / R`.
    pub orders: Vec<f64>,
    /// Frequency of each bin at the nominal speed, Hz.
    pub freq_hz: Vec<f64>,
    /// 0-pk amplitude spectrum of the selected component (before zeroing).
    pub amplitude: Vec<f64>,
    /// 0-pk amplitude after zeroing and band-pass.
    pub filtered_amplitude: Vec<f64>,
    /// First grid angle (rad); the grid is `theta0 + k 2pi / samples_per_rev`.
    pub theta0: f64,
    /// Grid angles (rad, mechanical; empty unless `map_to_time`) and the residual on them.
    pub angle: Vec<f64>,
    pub residual: Vec<f64>,
    /// Residual at the time samples covered by the grid, and their times (s).
    pub time: Vec<f64>,
    pub residual_time: Vec<f64>,
    /// (5.18).
    pub fi: f64,
    /// Existing method: `A(f_GF) / sum A_GM,i` (None without a fault frequency).
    pub fi_existing: Option<f64>,
    /// `A_GM,i`, i = 1..n_mesh_harmonics.
    pub mesh_amplitudes: Vec<f64>,
    pub peak_to_peak: f64,
    pub fault_amplitude: Option<f64>,
    /// Row-major `n_mesh_harmonics x (2 n_sidebands + 1)`: amplitude at `i f_GM + j f_GF`,
    /// `j = -n..n` (NaN beyond the spectrum). Empty without a fault frequency.
    pub sidebands: Vec<f64>,
    /// Amplitudes at `f_centre + j f_GF`, `j = -n..n`.
    pub band_sidebands: Vec<f64>,
    pub params: ResidualParams,
}

/// The pipeline: settings, FFT plans and work buffers.
///
/// ```
/// use empt_core::signal::{Current, ResidualConfig, ResonanceResidual};
/// use empt_core::signal::residual::Line;
/// use std::f64::consts::PI;
/// let fs = 10_000.0;
/// let n = 20_000;
/// let theta: Vec<f64> = (0..n).map(|i| 2.0 * PI * 10.0 * i as f64 / fs).collect();
/// // q current: DC, a mesh line at order 21 and a line at order 45 (450 Hz at 10 rev/s)
/// let q: Vec<f64> = theta.iter().map(|t| -3.5 + 0.1 * (21.0 * t).cos() + 0.01 * (45.0 * t).cos()).collect();
/// let d = vec![0.0; n];
/// let mut p = ResonanceResidual::new(ResidualConfig::new(fs, Line::Order(21.0))).unwrap();
/// let r = p.run(Current::Dq { d: &d, q: &q }, &theta).unwrap();
/// // within the cubic-interpolation bound (2 pi 45 / 1024)^4 of the order resampling
/// assert!((r.peak_to_peak - 0.02).abs() < 0.02 * 1e-3);
/// ```
pub struct ResonanceResidual {
    cfg: ResidualConfig,
    resampler: OrderResampler,
    planner: RealFftPlanner<f64>,
    d: Vec<f64>,
    y: Vec<f64>,
    spec: Vec<Complex64>,
    filt: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl ResonanceResidual {
    /// Validate the settings and build the pipeline.
    ///
    /// # Errors
    /// `InvalidParameter` for a bad setting.
    pub fn new(cfg: ResidualConfig) -> Result<Self, EmptError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            resampler: OrderResampler::new(),
            planner: RealFftPlanner::new(),
            d: Vec::new(),
            y: Vec::new(),
            spec: Vec::new(),
            filt: Vec::new(),
            scratch: Vec::new(),
        })
    }

    #[must_use]
    pub fn config(&self) -> &ResidualConfig {
        &self.cfg
    }

    /// Run on one record; `angle` is the mechanical rotor angle (rad), same length as the current.
    ///
    /// # Errors
    /// `WrongLength`, `NonFinite`, `NonMonotonic` (angle), `InvalidParameter` (band outside the
    /// usable range, too few revolutions, more mesh harmonics than the spectrum holds).
    pub fn run(&mut self, current: Current<'_>, angle: &[f64]) -> Result<ResidualResult, EmptError> {
        let cfg = self.cfg.clone();
        let n = angle.len();
        let theta = angle_from_encoder_counts(angle)?;
        let grid = self.resampler.plan_grid(&theta, cfg.fs, cfg.samples_per_rev, cfg.n_revs)?;
        let f_nom = cfg.nominal_speed_hz.unwrap_or(grid.mean_speed_hz);
        let to_order = |l: Line| match l {
            Line::Hz(f) => f / f_nom,
            Line::Order(o) => o,
        };
        let mesh_order = to_order(cfg.mesh);
        let fault_order = cfg.fault.map(to_order);
        let (lo, hi) = cfg.band.edges();
        let usable = grid.usable_hz(cfg.fs) * f_nom / grid.max_speed_hz;
        if hi >= usable {
            return Err(SignalError::InvalidParameter {
                field: "band_hz".into(),
                value: hi,
                allowed: format!(
                    "upper edge < {usable:.6} Hz (Nyquist of the time and angle grids at the fastest speed, {:.4} rev/s, mapped to the nominal {f_nom:.4} rev/s)",
                    grid.max_speed_hz
                ),
            }
            .into());
        }

        // Steps 1-2: dq component on the angle grid.
        let m = grid.len();
        self.y.resize(m, 0.0);
        match current {
            Current::Abc { a, b, c } if grid.anti_alias_hz.is_none() => {
                // Interpolate the phases to the grid, then Park at the exact grid angle, whose
                // sin/cos repeat every revolution: one table of p entries, no per-sample trig.
                resample_park(a, b, c, &theta, &grid, f64::from(cfg.pole_pairs), cfg.component, &mut self.y)?;
            }
            _ => {
                let mut x = std::mem::take(&mut self.d);
                x.resize(n, 0.0);
                match current {
                    Current::Abc { a, b, c } => {
                        park_component(a, b, c, &theta, f64::from(cfg.pole_pairs), cfg.component, &mut x)?;
                    }
                    Current::Dq { d, q } => {
                        check_len("current[:, 0]", d, n)?;
                        check_len("current[:, 1]", q, n)?;
                        check_finite("current[:, 0]", d)?;
                        check_finite("current[:, 1]", q)?;
                        match cfg.component {
                            Component::Q => x.copy_from_slice(q),
                            Component::D => x.copy_from_slice(d),
                            Component::Magnitude => {
                                x.iter_mut().zip(d.iter().zip(q)).for_each(|(o, (d, q))| *o = d.hypot(*q));
                            }
                        }
                    }
                }
                self.resampler.resample_into(&x, &theta, cfg.fs, &grid, &mut self.y)?;
                self.d = x; // keep the buffer for the next run
            }
        }

        // Step 3: FFT.
        let r2c = self.planner.plan_fft_forward(m);
        let c2r = self.planner.plan_fft_inverse(m);
        let nb = m / 2 + 1;
        self.spec.resize(nb, Complex64::new(0.0, 0.0));
        let need = r2c.get_scratch_len().max(c2r.get_scratch_len());
        self.scratch.resize(need, Complex64::new(0.0, 0.0));
        r2c.process_with_scratch(&mut self.y, &mut self.spec, &mut self.scratch)
            .map_err(|e| invalid("fft", m as f64, format!("realfft: {e}")))?;
        let mut amplitude = vec![0.0; nb];
        amplitudes_into(&self.spec, m, &mut amplitude);
        let r_revs = grid.n_revs as f64;
        let orders: Vec<f64> = (0..nb).map(|k| k as f64 / r_revs).collect();
        let freq_hz: Vec<f64> = orders.iter().map(|o| o * f_nom).collect();
        let bin_of = |o: f64| (o * r_revs).round();
        let w = cfg.zero_width as isize;
        let line_amp = |o: f64| -> f64 {
            let k = bin_of(o);
            if !(k >= 0.0 && (k as usize) < nb) {
                return f64::NAN;
            }
            let k = k as isize;
            let (a, b) = ((k - w).max(0) as usize, ((k + w) as usize).min(nb - 1));
            amplitude[a..=b].iter().map(|v| v * v).sum::<f64>().sqrt()
        };

        // Step 7 (denominator): mesh harmonic amplitudes.
        let mut mesh_amplitudes = Vec::with_capacity(cfg.n_mesh_harmonics);
        for i in 1..=cfg.n_mesh_harmonics {
            let a = line_amp(i as f64 * mesh_order);
            if a.is_nan() {
                return Err(SignalError::InvalidParameter {
                    field: "n_mesh_harmonics".into(),
                    value: cfg.n_mesh_harmonics as f64,
                    allowed: format!("mesh harmonics below the grid Nyquist ({} orders)", grid.samples_per_rev / 2),
                }
                .into());
            }
            mesh_amplitudes.push(a);
        }
        let sum_mesh: f64 = mesh_amplitudes.iter().sum();

        // Step 4: zero mesh harmonics and machine harmonics; step 5: band-pass.
        self.filt.clear();
        self.filt.extend_from_slice(&self.spec);
        let zero_at = |filt: &mut [Complex64], o: f64| {
            let k = bin_of(o) as isize;
            let (a, b) = ((k - w).max(0), (k + w).min(nb as isize - 1));
            for j in a..=b {
                filt[j as usize] = Complex64::new(0.0, 0.0);
            }
        };
        let mut n_mesh_zeroed = 0;
        loop {
            let o = (n_mesh_zeroed + 1) as f64 * mesh_order;
            if bin_of(o) >= nb as f64 {
                break;
            }
            zero_at(&mut self.filt, o);
            n_mesh_zeroed += 1;
        }
        let pp = f64::from(cfg.pole_pairs);
        for &h in &cfg.machine_harmonics {
            let o = h * pp;
            if bin_of(o) < nb as f64 {
                zero_at(&mut self.filt, o);
            }
        }
        for (f, s) in freq_hz.iter().zip(self.filt.iter_mut()) {
            if *f < lo || *f > hi {
                *s = Complex64::new(0.0, 0.0);
            }
        }
        self.filt[0].im = 0.0;
        if m % 2 == 0 {
            self.filt[nb - 1].im = 0.0;
        }
        let mut filtered_amplitude = vec![0.0; nb];
        amplitudes_into(&self.filt, m, &mut filtered_amplitude);

        // Step 6: inverse FFT.
        let mut residual = vec![0.0; m];
        c2r.process_with_scratch(&mut self.filt, &mut residual, &mut self.scratch)
            .map_err(|e| invalid("ifft", m as f64, format!("realfft: {e}")))?;
        let inv = 1.0 / m as f64;
        residual.iter_mut().for_each(|v| *v *= inv);
        let (mn, mx) = residual.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let peak_to_peak = mx - mn;
        let fi = if sum_mesh > 0.0 { peak_to_peak / sum_mesh } else { f64::NAN };

        // Existing indicator and sidebands.
        let ns = cfg.n_sidebands as isize;
        let (fault_amplitude, fi_existing, sidebands, band_sidebands) = match fault_order {
            Some(of) => {
                let fa = line_amp(of);
                let mut sb = Vec::new();
                for i in 1..=cfg.n_mesh_harmonics {
                    for j in -ns..=ns {
                        sb.push(line_amp(i as f64 * mesh_order + j as f64 * of));
                    }
                }
                let oc = 0.5 * (lo + hi) / f_nom;
                let bsb = (-ns..=ns).map(|j| line_amp(oc + j as f64 * of)).collect();
                (Some(fa), Some(if sum_mesh > 0.0 { fa / sum_mesh } else { f64::NAN }), sb, bsb)
            }
            None => (None, None, Vec::new(), Vec::new()),
        };

        let dtheta = grid.dtheta();
        let angle_grid: Vec<f64> =
            if cfg.map_to_time { (0..m).map(|k| grid.theta0 + k as f64 * dtheta).collect() } else { Vec::new() };
        let (i0, residual_time) =
            if cfg.map_to_time { angle_to_time(&residual, &theta, &grid) } else { (0, Vec::new()) };
        let time = (0..residual_time.len()).map(|k| (i0 + k) as f64 / cfg.fs).collect();

        let params = ResidualParams {
            fs: cfg.fs,
            pole_pairs: cfg.pole_pairs,
            component: cfg.component,
            mesh_order,
            mesh_frequency_hz: mesh_order * f_nom,
            fault_order,
            fault_frequency_hz: fault_order.map(|o| o * f_nom),
            band_hz: (lo, hi),
            machine_harmonics: cfg.machine_harmonics.clone(),
            n_mesh_harmonics: cfg.n_mesh_harmonics,
            zero_width: cfg.zero_width,
            samples_per_rev: grid.samples_per_rev,
            n_revs: grid.n_revs,
            n_resampled: m,
            nominal_speed_hz: f_nom,
            mean_speed_hz: grid.mean_speed_hz,
            min_speed_hz: grid.min_speed_hz,
            max_speed_hz: grid.max_speed_hz,
            anti_alias_hz: grid.anti_alias_hz,
            n_sidebands: cfg.n_sidebands,
            n_mesh_zeroed,
        };
        Ok(ResidualResult {
            orders,
            freq_hz,
            amplitude,
            filtered_amplitude,
            theta0: grid.theta0,
            angle: angle_grid,
            residual,
            time,
            residual_time,
            fi,
            fi_existing,
            mesh_amplitudes,
            peak_to_peak,
            fault_amplitude,
            sidebands,
            band_sidebands,
            params,
        })
    }
}

/// Phases -> one dq component on the angle grid (steps 1-2 fused, no anti-alias filter needed).
#[allow(clippy::too_many_arguments)]
fn resample_park(
    a: &[f64],
    b: &[f64],
    c: &[f64],
    theta: &[f64],
    grid: &crate::signal::OrderGrid,
    pole_pairs: f64,
    component: Component,
    out: &mut [f64],
) -> Result<(), SignalError> {
    let n = theta.len();
    for (name, x) in [("current[:, 0]", a), ("current[:, 1]", b), ("current[:, 2]", c)] {
        check_len(name, x, n)?;
        check_finite(name, x)?;
    }
    let p = grid.samples_per_rev;
    let dtheta = grid.dtheta();
    let third = 2.0 * std::f64::consts::PI / 3.0;
    // (cos, sin) of th_e at grid point j of a revolution: th_e repeats every p points.
    let table: Vec<[f64; 6]> = (0..p)
        .map(|j| {
            let th = pole_pairs * (grid.theta0 + j as f64 * dtheta);
            let (sa, ca) = th.sin_cos();
            let (sb, cb) = (th - third).sin_cos();
            let (sc, cc) = (th + third).sin_cos();
            [ca, cb, cc, sa, sb, sc]
        })
        .collect();
    let theta0 = grid.theta0;
    for_grid_chunks(out, |k0, chunk| {
        let mut j = start_index(theta, theta0 + k0 as f64 * dtheta);
        for (k, o) in chunk.iter_mut().enumerate() {
            let kk = k0 + k;
            let s = time_of_angle(theta, theta0 + kk as f64 * dtheta, &mut j);
            let base = ((s.floor() as isize) - 1).clamp(0, n as isize - 4) as usize;
            let w = lagrange4(s - (base + 1) as f64);
            let at = |x: &[f64]| w[0] * x[base] + w[1] * x[base + 1] + w[2] * x[base + 2] + w[3] * x[base + 3];
            let (ia, ib, ic) = (at(a), at(b), at(c));
            let t = &table[kk % p];
            let d = || (2.0 / 3.0) * (ia * t[0] + ib * t[1] + ic * t[2]);
            let q = || -(2.0 / 3.0) * (ia * t[3] + ib * t[4] + ic * t[5]);
            *o = match component {
                Component::Q => q(),
                Component::D => d(),
                Component::Magnitude => d().hypot(q()),
            };
        }
    });
    Ok(())
}
