//! The resonance-residual pipeline of Fig 5.13 and its fault indicator (5.18).
//!
//! 1. abc -> dq at the electrical angle `pole_pairs x theta_m` (or dq given directly);
//! 2. one current component (`q` by default) resampled to the shaft angle ([`super::order`]);
//! 3. real FFT over the `R` whole revolutions: bin `k` is shaft order `k/R`, shown in Hz at the
//!    nominal speed (`order x f_nom`, `f_nom` the record's mean speed unless given);
//! 4. bins within `+-zero_width` of every mesh harmonic below Nyquist and of the listed machine
//!    harmonics (orders of `f_e` as seen in the dq spectrum, i.e. shaft order `h x pole_pairs`)
//!    set to zero;
//! 5. brick-wall band-pass `[lo, hi]` Hz (at the nominal speed), decided on bins (below);
//! 6. inverse FFT -> residual `r(theta)`, also mapped back to the time samples;
//! 7. `FI = PP(r) / sum_{i in used} A_GM,i` (5.18), with the existing-method indicator
//!    `A(f_GF) / sum A_GM,i` from the unfiltered dq spectrum beside it.
//!
//! **Bin rules** (no knife edge where lines sit). Every line or band edge at shaft order `o` is
//! assigned the bin `round(o R)`. Lines of a record spanning whole periods lie on bins, where
//! `round` is insensitive to the last bits of `fs` or of the speed; `round` only flips at
//! half-integer `o R`, half-way between bins, where no line of the window sits. The pass band is
//! the set of bins `round(lo_order R) <= k <= round(hi_order R)` (both edges included),
//! `lo_order = lo / f_nom`, `hi_order = hi / f_nom`.
//!
//! **Whole periods** (`period_revs = P`, the gearbox's fundamental period in revolutions of the
//! measured shaft, e.g. 4 for a carrier turning once per 4 revolutions): the window is the
//! largest whole number of periods `n_periods` that fits and spans whole revolutions
//! (`R = n_periods P`), so every line of the gearbox (multiples of `1/P` orders) is on a bin.
//!
//! **Coincidences and the denominator of (5.18)**: mesh harmonics `i f_GM` (all zeroed ones),
//! listed machine harmonics (`h pole_pairs` orders), the fault line and the mesh sidebands
//! `i f_GM + j f_GF` (`i <= n_mesh_harmonics`, `0 < |j| <= n_sidebands`) that fall on the same
//! bin are listed in `coincidences`. A mesh harmonic `i <= n_mesh_harmonics` whose amplitude
//! window (`+-zero_width` bins) holds the bin of a listed machine harmonic is left out of the
//! sum of (5.18) (its amplitude cannot be told from the machine's); the rest are kept and
//! listed in `mesh_harmonics_used`. With none left, FI is NaN.
//!
//! **TSA indicator** `fi_tsa`: the resampled record averaged over its `n_periods` periods of
//! `P` revolutions (one revolution when `period_revs` is not given), then the same steps 3-7 on
//! the average (spectrum bins `k/P` orders). The zeroing and line-amplitude windows keep their
//! width in orders: `zero_width / n_periods` bins of the average (integer division).
//!
//! **Fault-order comb** (`comb_*`, with a fault line given): comb bins `round(j f_GF R)`,
//! `j = 1, 2, ..`, inside the comb band (`comb_band`, default the pass band; same bin rule; DC
//! and Nyquist excluded), except those within `+-zero_width` of a mesh or a listed machine
//! harmonic. Noise bins: the other bins of the comb band, except also those within
//! `+-zero_width` of a comb bin or of a mesh sideband. With `L` comb and `M` noise bins,
//! `sigma^2 = sum_noise |X_k|^2 / M` and `T = sum_comb |X_k|^2 / sigma^2`. Under white Gaussian
//! noise alone `(T/L) ~ F(2L, 2M)`; `comb_p_value = P(F > T/L) = I_{M/(M+T)}(M, L)`. A fault
//! order below one bin (`f_GF R < 1`) gives no comb (None).
//!
//! Line amplitudes (`A_GM,i`, the fault line, the sidebands) are the root-sum-square of the 0-pk
//! amplitudes over `+-zero_width` bins around the line: equal to the peak for a line on a bin,
//! and by Parseval close to the tone's amplitude when a little speed error spreads it.
//!
//! The pipeline holds its FFT plans (cached per length) and work buffers: plan once, run many
//! records of the same shape without re-planning.

use crate::error::{EmptError, SignalError};
use crate::signal::order::synchronous_average;
use crate::signal::order::{angle_to_time, smooth_count_angle, smooth_encoder, OrderResampler};
use crate::signal::park::{park_component, Phases};
use crate::signal::spectrum::amplitudes_into;
use crate::signal::split_fft::SplitRealFft;
use crate::signal::stats::f_sf;
use crate::signal::{check_finite, check_len, check_positive, check_rows, invalid};
use realfft::num_complex::Complex64;
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Which current signal is analysed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Component {
    /// `i_q`: torque-producing; the torsional vibration modulates it most (default).
    #[default]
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

/// The current as measured: three phases, or already in dq; as columns, or as the rows of an
/// `(n, 3)` / `(n, 2)` row-major array (`[a0, b0, c0, a1, ...]`, read in place).
#[derive(Debug, Clone, Copy)]
pub enum Current<'a> {
    Abc { a: &'a [f64], b: &'a [f64], c: &'a [f64] },
    Dq { d: &'a [f64], q: &'a [f64] },
    AbcRows(&'a [f64]),
    DqRows(&'a [f64]),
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
    /// Revolutions analysed; default all whole revolutions (all whole periods with
    /// `period_revs`, of which it must then be a multiple).
    pub n_revs: Option<usize>,
    /// Fundamental period of the gearbox in revolutions of the measured shaft (e.g. 4.0 for a
    /// carrier turning once per 4 revolutions); a rational `a/d` with `d <= 1024`. The window
    /// becomes the largest whole number of periods that fits; also the TSA period.
    pub period_revs: Option<f64>,
    /// Band of the fault-order comb statistic (Hz at the nominal speed); default `band`.
    pub comb_band: Option<Band>,
    /// The angle is an encoder count (`floor(theta / Delta) Delta`, `Delta = 2 pi / counts`):
    /// smooth it with [`crate::signal::order::angle_from_encoder`] before resampling.
    pub encoder_counts_per_rev: Option<u32>,
    /// Speed (rev/s) used to convert Hz <-> orders; default the record's mean speed.
    pub nominal_speed_hz: Option<f64>,
    /// Sidebands `+-1..n` of `f_GF` reported around each mesh harmonic and the band centre.
    pub n_sidebands: usize,
    /// Also map the residual back to the time samples (default true; the Python layer maps
    /// lazily, on first access, with [`crate::signal::order::angle_to_time`]).
    pub map_to_time: bool,
    /// Return the full-length residual in [`ResidualResult::residual`] (default true). When
    /// false (and `map_to_time` is false) it is left empty, to be made on demand from
    /// [`ResidualResult::band_spectrum`] by [`residual_from_band`], and the crest-to-trough is
    /// found on an exact copy of the residual at every `d`-th grid point (`d` the largest
    /// divisor of the grid length up to 8 that keeps 32 samples per period of the band's top
    /// bin): the same trigonometric polynomial, a shorter inverse FFT.
    pub keep_residual: bool,
}

/// Most lines of one kind (mesh harmonics, listed machine harmonics) and widest zeroing window
/// (bins) a configuration may ask for.
pub const MAX_LINES: usize = 10_000;
/// Most sidebands `+-1..n` a configuration may ask for.
pub const MAX_SIDEBANDS: usize = 1_000;
/// Densest angle grid, samples per revolution (`2^22`: 4 MHz sampling of a 1 rev/s shaft).
pub const MAX_SAMPLES_PER_REV: usize = 1 << 22;
/// Highest sample rate, Hz.
pub const MAX_FS: f64 = 1e9;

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
            period_revs: None,
            comb_band: None,
            encoder_counts_per_rev: None,
            nominal_speed_hz: None,
            n_sidebands: 3,
            map_to_time: true,
            keep_residual: true,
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
        if let Some(p) = self.period_revs {
            check_positive("period_revs", p)?;
            period_denominator(p)?;
        }
        if let Some(b) = self.comb_band {
            let (lo, hi) = b.edges();
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
                return Err(invalid(
                    "comb_band_hz",
                    if lo.is_finite() && lo >= 0.0 { hi } else { lo },
                    "finite 0 <= lo < hi",
                ));
            }
        }
        if self.n_mesh_harmonics == 0 || self.n_mesh_harmonics > MAX_LINES {
            return Err(invalid("n_mesh_harmonics", self.n_mesh_harmonics as f64, format!("in [1, {MAX_LINES}]")));
        }
        if self.zero_width > MAX_LINES {
            return Err(invalid("zero_width", self.zero_width as f64, format!("in [0, {MAX_LINES}] bins")));
        }
        if self.n_sidebands > MAX_SIDEBANDS {
            return Err(invalid("n_sidebands", self.n_sidebands as f64, format!("in [0, {MAX_SIDEBANDS}]")));
        }
        if self.pole_pairs > 1000 {
            return Err(invalid("pole_pairs", f64::from(self.pole_pairs), "in [1, 1000]"));
        }
        if self.machine_harmonics.len() > MAX_LINES {
            return Err(invalid(
                "machine_harmonics",
                self.machine_harmonics.len() as f64,
                format!("at most {MAX_LINES} entries"),
            ));
        }
        if let Some(p) = self.samples_per_rev {
            if !(4..=MAX_SAMPLES_PER_REV).contains(&p) {
                return Err(invalid("samples_per_rev", p as f64, format!("in [4, {MAX_SAMPLES_PER_REV}]")));
            }
        }
        if self.fs > MAX_FS {
            return Err(invalid("fs", self.fs, format!("finite and in (0, {MAX_FS:e}] Hz")));
        }
        if let Some(v) = self.nominal_speed_hz {
            check_positive("nominal_speed_hz", v)?;
        }
        Ok(())
    }
}

/// Every value the run used, so that a result can be reproduced.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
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
    /// Anti-alias cut-off in orders (see [`crate::signal::OrderGrid::anti_alias_order`]).
    pub anti_alias_order: Option<f64>,
    pub n_sidebands: usize,
    /// Mesh harmonics whose bins were zeroed (all below the grid Nyquist).
    pub n_mesh_zeroed: usize,
    /// The gearbox period as given (None: not given).
    pub period_revs: Option<f64>,
    /// Period of the time-synchronous average, revolutions (`period_revs`, else 1).
    pub tsa_period_revs: f64,
    /// Whole periods of `tsa_period_revs` in the window: `n_revs / tsa_period_revs`.
    pub n_periods: usize,
    /// Pass band as bins of the record's spectrum, both included (see the module docs).
    pub band_bins: (usize, usize),
    /// Band of the comb statistic, Hz, and its bins.
    pub comb_band_hz: (f64, f64),
    pub comb_band_bins: (usize, usize),
}

/// A line that the pipeline knows of, for [`Coincidence`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineKind {
    /// Mesh harmonic `i` (order `i x mesh_order`).
    Mesh(usize),
    /// Listed machine harmonic `h` (order `h x pole_pairs`).
    Machine(f64),
    /// The fault line `f_GF`.
    Fault,
    /// Mesh sideband `harmonic x f_GM + j x f_GF`.
    Sideband { harmonic: usize, j: isize },
}

impl LineKind {
    /// `"mesh:2"`, `"machine:21"`, `"fault"`, `"sideband:1:+3"`.
    #[must_use]
    pub fn label(&self) -> String {
        match self {
            LineKind::Mesh(i) => format!("mesh:{i}"),
            LineKind::Machine(h) => format!("machine:{h}"),
            LineKind::Fault => "fault".to_string(),
            LineKind::Sideband { harmonic, j } => format!("sideband:{harmonic}:{j:+}"),
        }
    }
}

impl serde::Serialize for LineKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.label())
    }
}

/// Two or more known lines on one bin of the record's spectrum.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Coincidence {
    pub bin: usize,
    /// Shaft order of the bin, `bin / R`.
    pub order: f64,
    pub lines: Vec<LineKind>,
}

/// Output of one run.
/// Serialised, it holds the scalars, `params` and `coincidences`; the arrays (`#[serde(skip)]`)
/// are handed over as they are.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ResidualResult {
    /// 0-pk amplitude spectrum (bins at the shaft orders [`Self::orders`]) of the selected component (before zeroing).
    #[serde(skip)]
    pub amplitude: Vec<f64>,
    /// 0-pk amplitude after zeroing and band-pass.
    #[serde(skip)]
    pub filtered_amplitude: Vec<f64>,
    /// First grid angle (rad); the grid is `theta0 + k 2pi / samples_per_rev`.
    pub theta0: f64,
    /// Grid angles (rad, mechanical; empty unless `map_to_time`) and the residual on them.
    #[serde(skip)]
    pub angle: Vec<f64>,
    #[serde(skip)]
    pub residual: Vec<f64>,
    /// The band's bins `band_bins.0..=band_bins.1` of the filtered spectrum, scaled so that the
    /// unnormalised inverse real FFT of length `n_revs x samples_per_rev` gives
    /// [`Self::residual`] ([`residual_from_band`]).
    #[serde(skip)]
    pub band_spectrum: Vec<Complex64>,
    /// Residual at the time samples covered by the grid, and their times (s, from the first
    /// sample of the input record).
    #[serde(skip)]
    pub time: Vec<f64>,
    #[serde(skip)]
    pub residual_time: Vec<f64>,
    /// (5.18).
    pub fi: f64,
    /// Existing method: `A(f_GF) / sum A_GM,i` (None without a fault frequency).
    pub fi_existing: Option<f64>,
    /// `A_GM,i`, i = 1..n_mesh_harmonics.
    #[serde(skip)]
    pub mesh_amplitudes: Vec<f64>,
    pub peak_to_peak: f64,
    pub fault_amplitude: Option<f64>,
    /// Row-major `n_mesh_harmonics x (2 n_sidebands + 1)`: amplitude at `i f_GM + j f_GF`,
    /// `j = -n..n` (NaN beyond the spectrum). Empty without a fault frequency.
    #[serde(skip)]
    pub sidebands: Vec<f64>,
    /// Amplitudes at `f_centre + j f_GF`, `j = -n..n`.
    #[serde(skip)]
    pub band_sidebands: Vec<f64>,
    /// Mesh harmonics (1-based) counted in the denominator of (5.18).
    pub mesh_harmonics_used: Vec<usize>,
    /// Known lines sharing a bin (module docs).
    pub coincidences: Vec<Coincidence>,
    /// (5.18) on the time-synchronous average over `n_periods` periods.
    pub fi_tsa: f64,
    pub peak_to_peak_tsa: f64,
    /// Band-passed residual of the average, one period (`tsa_period_revs x samples_per_rev`).
    #[serde(skip)]
    pub residual_tsa: Vec<f64>,
    /// Fault-order comb: `T`, `L`, `M`, `P(F(2L, 2M) > T/L)` (None without a fault line or
    /// without comb or noise bins), and the orders of the comb bins.
    pub comb_statistic: Option<f64>,
    pub comb_lines: usize,
    pub comb_noise_bins: usize,
    pub comb_p_value: Option<f64>,
    #[serde(skip)]
    pub comb_orders: Vec<f64>,
    /// Mean of the analysed component (time domain) over each whole gearbox period of the
    /// record (`tsa_period_revs` revolutions of the angle, from its first sample): a start-up
    /// transient shows as a first mean off the later ones (`empt.detect` warns).
    #[serde(skip)]
    pub period_means: Vec<f64>,
    pub params: ResidualParams,
}

impl ResidualResult {
    /// Shaft order of each bin of [`Self::amplitude`], `k / R` (`R = params.n_revs`).
    #[must_use]
    pub fn orders(&self) -> Vec<f64> {
        let r = self.params.n_revs as f64;
        (0..self.amplitude.len()).map(|k| k as f64 / r).collect()
    }

    /// Frequency of each bin at the nominal speed, Hz: [`Self::orders`] times
    /// `params.nominal_speed_hz`.
    #[must_use]
    pub fn freq_hz(&self) -> Vec<f64> {
        let f = self.params.nominal_speed_hz;
        self.orders().into_iter().map(|o| o * f).collect()
    }
}

/// What [`ResonanceResidual::prepare`] takes from a record for [`ResonanceResidual::finish`].
#[derive(Debug)]
pub struct Prepared<'a> {
    /// the smoothed angle (the record's own where it is used as given), trimmed
    theta: std::borrow::Cow<'a, [f64]>,
    trim: usize,
    grid: crate::signal::OrderGrid,
    f_nom: f64,
    mesh_order: f64,
    fault_order: Option<f64>,
    band: (f64, f64),
    comb: (f64, f64),
    /// the current's component at the record's samples
    x: Vec<f64>,
}

impl<'a> Prepared<'a> {
    /// The same, with an angle that borrows the record copied into `buf` (its memory reused):
    /// the record may then change or go.
    #[must_use]
    pub fn angle_in(self, buf: &mut Vec<f64>) -> Prepared<'_> {
        let theta = match self.theta {
            std::borrow::Cow::Borrowed(t) => {
                buf.clear();
                buf.extend_from_slice(t);
                std::borrow::Cow::Borrowed(&buf[..])
            }
            std::borrow::Cow::Owned(t) => std::borrow::Cow::Owned(t),
        };
        Prepared { theta, ..self }
    }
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
/// // the grid (1024 per revolution) is off the samples: 12-point Lagrange interpolation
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
    /// the grid-length transforms of the last two grid lengths (a sweep alternating two record
    /// lengths re-plans neither), most recent last
    ffts: Vec<SplitRealFft>,
    /// without `keep_residual`: the decimated residual's transform, spectrum and samples
    crest_fft: Option<SplitRealFft>,
    crest_spec: Vec<Complex64>,
    crest_x: Vec<f64>,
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
            ffts: Vec::new(),
            crest_fft: None,
            crest_spec: Vec::new(),
            crest_x: Vec::new(),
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
        let p = self.prepare(current, angle)?;
        self.finish(p)
    }

    /// The first part of [`Self::run`], the only one that reads `current`: the record's smoothed
    /// angle, the analysis grid and the settings checked against them, and the current's
    /// component at the record's samples. A caller that may read its inputs only for a while
    /// (the Python binding reads numpy's memory while it holds the interpreter's lock) calls
    /// this, makes the angle its own ([`Prepared::angle_in`]) and runs [`Self::finish`] after.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn prepare<'a>(&mut self, current: Current<'_>, angle: &'a [f64]) -> Result<Prepared<'a>, EmptError> {
        let cfg = &self.cfg;
        // An encoder angle is smoothed; its first and last `trim` samples (one-sided fits)
        // are left out of the record.
        let (theta, trim) = match cfg.encoder_counts_per_rev {
            Some(c) => {
                let (mut t, h) = smooth_encoder(angle, c)?;
                t.truncate(t.len() - h);
                t.drain(..h);
                (std::borrow::Cow::Owned(t), h)
            }
            None => (smooth_count_angle(angle)?, 0),
        };
        let n = theta.len();
        let current = if trim == 0 {
            current
        } else {
            let full = angle.len();
            match current {
                Current::Abc { a, b, c } => Current::Abc {
                    a: trimmed("current[:, 0]", a, full, trim)?,
                    b: trimmed("current[:, 1]", b, full, trim)?,
                    c: trimmed("current[:, 2]", c, full, trim)?,
                },
                Current::Dq { d, q } => Current::Dq {
                    d: trimmed("current[:, 0]", d, full, trim)?,
                    q: trimmed("current[:, 1]", q, full, trim)?,
                },
                Current::AbcRows(r) => Current::AbcRows(trimmed_rows("current", r, 3, full, trim)?),
                Current::DqRows(r) => Current::DqRows(trimmed_rows("current", r, 2, full, trim)?),
            }
        };
        let (n_revs_req, den) = window_revs(&cfg, &theta)?;
        let mut grid = self.resampler.plan_grid(&theta, cfg.fs, cfg.samples_per_rev, n_revs_req)?;
        if !grid.samples_per_rev.is_multiple_of(den) {
            // the period `a/den` revolutions must hold whole grid samples
            if cfg.samples_per_rev.is_some() {
                return Err(invalid(
                    "samples_per_rev",
                    grid.samples_per_rev as f64,
                    format!("a multiple of {den} (period_revs = a/{den} revolutions must hold whole samples)"),
                )
                .into());
            }
            let p = grid.samples_per_rev.next_multiple_of(den);
            grid = self.resampler.plan_grid(&theta, cfg.fs, Some(p), n_revs_req)?;
        }
        let f_nom = cfg.nominal_speed_hz.unwrap_or(grid.mean_speed_hz);
        let to_order = |l: Line| match l {
            Line::Hz(f) => f / f_nom,
            Line::Order(o) => o,
        };
        if let Some(v) = cfg.nominal_speed_hz {
            let (lo, hi) = (0.5 * grid.min_speed_hz, 2.0 * grid.max_speed_hz);
            if !(v >= lo && v <= hi) {
                return Err(invalid(
                    "nominal_speed_hz",
                    v,
                    format!("in [{lo:.6}, {hi:.6}] rev/s (half the record's slowest to twice its fastest speed)"),
                )
                .into());
            }
        }
        let mesh_order = to_order(cfg.mesh);
        let fault_order = cfg.fault.map(to_order);
        // a line must be at least one bin of the record's spectrum away from 0
        let min_order = 1.0 / grid.n_revs as f64;
        for (field, line, order) in [("mesh", Some(cfg.mesh), Some(mesh_order)), ("fault", cfg.fault, fault_order)] {
            if let (Some(line), Some(o)) = (line, order) {
                if o < min_order {
                    let (name, value, allowed) = match line {
                        Line::Hz(f) => (
                            format!("{field}_frequency_hz"),
                            f,
                            format!(
                                ">= {:.6} Hz (one line of the spectrum of {} revolutions at {f_nom:.4} rev/s)",
                                min_order * f_nom,
                                grid.n_revs
                            ),
                        ),
                        Line::Order(o) => (
                            format!("{field}_order"),
                            o,
                            format!(">= {min_order:.6} (one line of the spectrum of {} revolutions)", grid.n_revs),
                        ),
                    };
                    return Err(invalid(&name, value, allowed).into());
                }
            }
        }
        let (lo, hi) = cfg.band.edges();
        let (clo, chi) = cfg.comb_band.unwrap_or(cfg.band).edges();
        let usable = grid.usable_hz(cfg.fs) * f_nom / grid.max_speed_hz;
        for (field, edge) in [("band_hz", hi), ("comb_band_hz", chi)] {
            if edge >= usable {
                return Err(SignalError::InvalidParameter {
                    field: field.into(),
                    value: edge,
                    allowed: format!(
                        "upper edge < {usable:.6} Hz (Nyquist of the time and angle grids at the fastest speed, {:.4} rev/s, mapped to the nominal {f_nom:.4} rev/s)",
                        grid.max_speed_hz
                    ),
                }
                .into());
            }
        }
        // the mesh harmonics of (5.18)'s sum must reach the grid unfiltered: a coarse user grid's
        // anti-alias taper would scale the denominator down (a 3 % drop of the third harmonic
        // on 160 samples per revolution)
        let usable_order = grid.usable_order(cfg.fs);
        let top = cfg.n_mesh_harmonics as f64 * mesh_order;
        if cfg.n_mesh_harmonics > 0 && top >= usable_order {
            let fits = (usable_order / mesh_order * (1.0 - 1e-12)).floor();
            let mut allowed = format!(
                "<= {fits} (mesh harmonics below order {usable_order:.4}, what the angle grid of {} samples per revolution and the time grid pass untouched at every speed)",
                grid.samples_per_rev
            );
            if grid.anti_alias_order.is_some() {
                allowed.push_str(&format!("; or samples_per_rev >= {}", (top / (0.8 * 0.45)).ceil() as usize + 1));
            }
            return Err(invalid("n_mesh_harmonics", cfg.n_mesh_harmonics as f64, allowed).into());
        }

        // Steps 1-2: dq component on the angle grid.
        // Phase currents are turned into dq at the samples' own angles, then resampled: a
        // component that is nearly constant is what the interpolator sees. Interpolating the
        // phases to the grid times and transforming at the grid angles instead multiplies every
        // error of the time-of-angle inversion by the phases' f_e slope: on the testbed (generator
        // angle carrying its mesh-frequency vibration) that left a healthy FI of 8.2e-5 against
        // 1.5e-7 from the same record given in dq.
        let mut x = std::mem::take(&mut self.d);
        x.resize(n, 0.0);
        match current {
            Current::Abc { a, b, c } => {
                park_component(Phases::Columns(a, b, c), &theta, f64::from(cfg.pole_pairs), cfg.component, &mut x)?;
            }
            Current::AbcRows(r) => {
                park_component(Phases::Rows(r), &theta, f64::from(cfg.pole_pairs), cfg.component, &mut x)?;
            }
            Current::DqRows(r) => {
                check_rows("current", r, 2, n)?;
                let dq = r.chunks_exact(2);
                match cfg.component {
                    Component::Q => x.iter_mut().zip(dq).for_each(|(o, v)| *o = v[1]),
                    Component::D => x.iter_mut().zip(dq).for_each(|(o, v)| *o = v[0]),
                    Component::Magnitude => x.iter_mut().zip(dq).for_each(|(o, v)| *o = v[0].hypot(v[1])),
                }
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
        Ok(Prepared { theta, trim, grid, f_nom, mesh_order, fault_order, band: (lo, hi), comb: (clo, chi), x })
    }

    /// The rest of [`Self::run`] on what [`Self::prepare`] took from the record.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn finish(&mut self, p: Prepared<'_>) -> Result<ResidualResult, EmptError> {
        let cfg = self.cfg.clone();
        let Prepared { theta, trim, grid, f_nom, mesh_order, fault_order, band: (lo, hi), comb: (clo, chi), x } = p;
        let m = grid.len();
        self.y.resize(m, 0.0);
        self.resampler.resample_into(&x, &theta, cfg.fs, &grid, &mut self.y)?;
        let tsa_period_revs = cfg.period_revs.unwrap_or(1.0);
        let period_means = period_means(&x, &theta, tsa_period_revs * std::f64::consts::TAU);
        self.d = x; // keep the buffer for the next run

        // Time-synchronous average of the angle record (before the FFT consumes `y`).
        let period_len = (tsa_period_revs * grid.samples_per_rev as f64).round() as usize;
        let tsa = synchronous_average(&self.y, period_len)?;
        let n_periods = m / period_len;

        // Step 3: FFT.
        match self.ffts.iter().position(|f| f.len() == m) {
            Some(i) => {
                let f = self.ffts.remove(i);
                self.ffts.push(f);
            }
            None => {
                if self.ffts.len() == 2 {
                    self.ffts.remove(0); // the least recently used
                }
                self.ffts.push(SplitRealFft::new(&mut self.planner, m));
            }
        }
        let fft = self.ffts.last_mut().expect("planned just above");
        let nb = m / 2 + 1;
        self.spec.resize(nb, Complex64::new(0.0, 0.0));
        fft.forward(&self.y, &mut self.spec).map_err(|e| invalid("fft", m as f64, format!("realfft: {e}")))?;
        let mut amplitude = crate::resources::zeroed(nb);
        amplitudes_into(&self.spec, m, &mut amplitude, 0..=nb - 1);
        let r_revs = grid.n_revs as f64;
        let bins = Bins { per_order: r_revs, nb };
        let w = cfg.zero_width;
        let pp = f64::from(cfg.pole_pairs);

        // Known lines: mesh harmonics below Nyquist, listed machine harmonics below Nyquist.
        let n_mesh_zeroed = (1..).take_while(|&i| bins.of(i as f64 * mesh_order).is_some()).count();
        let mesh_bins: Vec<usize> = (1..=n_mesh_zeroed).filter_map(|i| bins.of(i as f64 * mesh_order)).collect();
        let machine: Vec<(f64, usize)> =
            cfg.machine_harmonics.iter().filter_map(|&h| bins.of(h * pp).map(|k| (h, k))).collect();

        // Step 7 (denominator): mesh harmonic amplitudes, and which of them enter the sum.
        if cfg.n_mesh_harmonics > n_mesh_zeroed {
            return Err(SignalError::InvalidParameter {
                field: "n_mesh_harmonics".into(),
                value: cfg.n_mesh_harmonics as f64,
                allowed: format!("mesh harmonics below the grid Nyquist ({} orders)", grid.samples_per_rev / 2),
            }
            .into());
        }
        let mesh_amplitudes: Vec<f64> =
            mesh_bins[..cfg.n_mesh_harmonics].iter().map(|&k| window_rss(&amplitude, k, w)).collect();
        let mesh_harmonics_used: Vec<usize> = (1..=cfg.n_mesh_harmonics)
            .filter(|&i| machine.iter().all(|&(_, km)| km.abs_diff(mesh_bins[i - 1]) > w))
            .collect();
        let sum_mesh: f64 = mesh_harmonics_used.iter().map(|&i| mesh_amplitudes[i - 1]).sum();
        let ratio = |x: f64| if sum_mesh > 0.0 { x / sum_mesh } else { f64::NAN };

        // Step 4: zero mesh harmonics and machine harmonics; step 5: band-pass on bins.
        let band_bins = bins.band(lo / f_nom, hi / f_nom);
        let (blo, bhi) = band_bins;
        // only the band's bins are copied (band-pass), then the known lines' windows zeroed
        self.filt.clear();
        self.filt.resize(nb, Complex64::new(0.0, 0.0));
        self.filt[blo..=bhi].copy_from_slice(&self.spec[blo..=bhi]);
        for &k in mesh_bins.iter().chain(machine.iter().map(|(_, k)| k)) {
            zero_window(&mut self.filt, k, w);
        }
        if m % 2 == 0 {
            self.filt[nb - 1].im = 0.0;
        }
        self.filt[0].im = 0.0;
        // zero outside the band (a zeroed allocation: its pages outside the band stay untouched)
        let mut filtered_amplitude = vec![0.0; nb];
        amplitudes_into(&self.filt, m, &mut filtered_amplitude, blo..=bhi);

        // Step 6: inverse FFT (its 1/m applied to the band's bins before it).
        let inv = 1.0 / m as f64;
        self.filt[blo..=bhi].iter_mut().for_each(|v| *v *= inv);
        // the band's bins for a finer evaluation of the peak-to-peak (the inverse overwrites them)
        let band_copy = self.filt[blo..=bhi].to_vec();
        let full = cfg.keep_residual || cfg.map_to_time;
        let d = if full { 1 } else { crest_decimation(m, bhi) };
        let (residual, peak_to_peak) = if d == 1 {
            let mut residual = crate::resources::zeroed(m);
            fft.inverse(&mut self.filt, &mut residual)
                .map_err(|e| invalid("ifft", m as f64, format!("realfft: {e}")))?;
            let pp = band_peak_to_peak(&residual, &band_copy, band_bins, &mut self.planner)?;
            (if full { residual } else { Vec::new() }, pp)
        } else {
            // the residual at grid points d k: the same bins under an inverse of length m / d
            // (e^{2 pi i b (d k) / m} = e^{2 pi i b k / (m/d)}, every bin below (m/d)/2)
            let l = m / d;
            if self.crest_fft.as_ref().map(SplitRealFft::len) != Some(l) {
                self.crest_fft = Some(SplitRealFft::new(&mut self.planner, l));
            }
            self.crest_spec.clear();
            self.crest_spec.resize(l / 2 + 1, Complex64::new(0.0, 0.0));
            self.crest_spec[blo..=bhi].copy_from_slice(&band_copy);
            self.crest_x.resize(l, 0.0);
            let f = self.crest_fft.as_mut().expect("planned just above");
            f.inverse(&mut self.crest_spec, &mut self.crest_x)
                .map_err(|e| invalid("ifft", l as f64, format!("realfft: {e}")))?;
            (Vec::new(), band_peak_to_peak(&self.crest_x, &band_copy, band_bins, &mut self.planner)?)
        };
        let fi = ratio(peak_to_peak);

        // Existing indicator and sidebands.
        let ns = cfg.n_sidebands as isize;
        let line_amp = |o: f64| bins.of(o).map_or(f64::NAN, |k| window_rss(&amplitude, k, w));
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
                (Some(fa), Some(ratio(fa)), sb, bsb)
            }
            None => (None, None, Vec::new(), Vec::new()),
        };

        // Coincidences: known lines sharing a bin.
        let mut lines: Vec<(usize, LineKind)> = Vec::new();
        lines.extend(mesh_bins.iter().enumerate().map(|(i, &k)| (k, LineKind::Mesh(i + 1))));
        lines.extend(machine.iter().map(|&(h, k)| (k, LineKind::Machine(h))));
        let mut sideband_bins = Vec::new();
        if let Some(of) = fault_order {
            if let Some(k) = bins.of(of) {
                lines.push((k, LineKind::Fault));
            }
            for harmonic in 1..=n_mesh_zeroed {
                for j in (-ns..=ns).filter(|&j| j != 0) {
                    if let Some(k) = bins.of(harmonic as f64 * mesh_order + j as f64 * of) {
                        sideband_bins.push(k);
                        if harmonic <= cfg.n_mesh_harmonics {
                            lines.push((k, LineKind::Sideband { harmonic, j }));
                        }
                    }
                }
            }
        }
        let coincidences = coincidences_of(lines, r_revs);

        // Fault-order comb against the noise of the comb band.
        let comb_band_bins = bins.band(clo / f_nom, chi / f_nom);
        let comb = fault_order.map(|of| {
            let excluded =
                |k: usize| mesh_bins.iter().chain(machine.iter().map(|(_, k)| k)).any(|&l| l.abs_diff(k) <= w);
            comb_statistic(&self.spec, m, comb_band_bins, &bins, of, w, &excluded, &sideband_bins)
        });
        let (comb_statistic, comb_lines, comb_noise_bins, comb_p_value, comb_orders) = match comb {
            Some(c) => (c.statistic, c.lines, c.noise_bins, c.p_value, c.orders),
            None => (None, 0, 0, None, Vec::new()),
        };

        // (5.18) on the time-synchronous average.
        let (fi_tsa, peak_to_peak_tsa, residual_tsa) = {
            let l = tsa.len();
            let mut y = tsa;
            let r2c = self.planner.plan_fft_forward(l);
            let c2r = self.planner.plan_fft_inverse(l);
            let nbt = l / 2 + 1;
            let mut spec = vec![Complex64::new(0.0, 0.0); nbt];
            let mut scratch = vec![Complex64::new(0.0, 0.0); r2c.get_scratch_len().max(c2r.get_scratch_len())];
            r2c.process_with_scratch(&mut y, &mut spec, &mut scratch)
                .map_err(|e| invalid("fft", l as f64, format!("realfft: {e}")))?;
            let mut amp = vec![0.0; nbt];
            amplitudes_into(&spec, l, &mut amp, 0..=nbt - 1);
            let tb = Bins { per_order: tsa_period_revs, nb: nbt };
            let wt = w / n_periods;
            let mut den = 0.0;
            for &i in &mesh_harmonics_used {
                if let Some(k) = tb.of(i as f64 * mesh_order) {
                    den += window_rss(&amp, k, wt);
                }
            }
            for i in 1.. {
                match tb.of(i as f64 * mesh_order) {
                    Some(k) => zero_window(&mut spec, k, wt),
                    None => break,
                }
            }
            for &(h, _) in &machine {
                if let Some(k) = tb.of(h * pp) {
                    zero_window(&mut spec, k, wt);
                }
            }
            let tband = tb.band(lo / f_nom, hi / f_nom);
            band_pass(&mut spec, tband);
            spec[0].im = 0.0;
            if l % 2 == 0 {
                spec[nbt - 1].im = 0.0;
            }
            let inv = 1.0 / l as f64;
            let band_copy: Vec<Complex64> = spec[tband.0..=tband.1].iter().map(|v| v * inv).collect();
            let mut r = vec![0.0; l];
            c2r.process_with_scratch(&mut spec, &mut r, &mut scratch)
                .map_err(|e| invalid("ifft", l as f64, format!("realfft: {e}")))?;
            r.iter_mut().for_each(|v| *v *= inv);
            let ppt = band_peak_to_peak(&r, &band_copy, tband, &mut self.planner)?;
            (if den > 0.0 { ppt / den } else { f64::NAN }, ppt, r)
        };

        let dtheta = grid.dtheta();
        let angle_grid: Vec<f64> =
            if cfg.map_to_time { (0..m).map(|k| grid.theta0 + k as f64 * dtheta).collect() } else { Vec::new() };
        let (i0, residual_time) =
            if cfg.map_to_time { angle_to_time(&residual, &theta, &grid) } else { (0, Vec::new()) };
        let time = (0..residual_time.len()).map(|k| (trim + i0 + k) as f64 / cfg.fs).collect();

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
            anti_alias_order: grid.anti_alias_order,
            n_sidebands: cfg.n_sidebands,
            n_mesh_zeroed,
            period_revs: cfg.period_revs,
            tsa_period_revs,
            n_periods,
            band_bins,
            comb_band_hz: (clo, chi),
            comb_band_bins,
        };
        Ok(ResidualResult {
            amplitude,
            filtered_amplitude,
            theta0: grid.theta0,
            angle: angle_grid,
            residual,
            band_spectrum: band_copy,
            time,
            residual_time,
            fi,
            fi_existing,
            mesh_amplitudes,
            peak_to_peak,
            fault_amplitude,
            sidebands,
            band_sidebands,
            mesh_harmonics_used,
            coincidences,
            fi_tsa,
            peak_to_peak_tsa,
            residual_tsa,
            comb_statistic,
            comb_lines,
            comb_noise_bins,
            comb_p_value,
            comb_orders,
            period_means,
            params,
        })
    }
}

/// Means of `x` over the whole periods of `period` rad of `angle` (from its first sample; the
/// last, incomplete period is left out).
fn period_means(x: &[f64], angle: &[f64], period: f64) -> Vec<f64> {
    let Some(&a0) = angle.first() else { return vec![] };
    let n_whole = ((angle[angle.len() - 1] - a0) / period).floor().max(0.0) as usize;
    let per_rad = 1.0 / period;
    // the period of a sample (the angle does not fall below its first sample: truncation is
    // the floor); it never decreases along the record, so each period is one run of samples,
    // found by bisection and summed in four lanes
    let period_of = |a: f64| ((a - a0) * per_rad) as usize;
    let mut start = 0;
    (0..n_whole)
        .map(|g| {
            let end = start + angle[start..].partition_point(|&a| period_of(a) <= g);
            let run = &x[start..end];
            start = end;
            if run.is_empty() {
                return f64::NAN;
            }
            let mut acc = [0.0f64; 4];
            let mut quads = run.chunks_exact(4);
            for q in &mut quads {
                for (a, v) in acc.iter_mut().zip(q) {
                    *a += v;
                }
            }
            let tail: f64 = quads.remainder().iter().sum();
            ((acc[0] + acc[1]) + (acc[2] + acc[3]) + tail) / run.len() as f64
        })
        .collect()
}

/// The rows of a row-major `(full, cols)` array `x` without its first and last `trim` rows.
fn trimmed_rows<'a>(
    field: &str,
    x: &'a [f64],
    cols: usize,
    full: usize,
    trim: usize,
) -> Result<&'a [f64], SignalError> {
    if x.len() != cols * full {
        return Err(SignalError::WrongLength { field: field.into(), expected: full, found: x.len() / cols });
    }
    Ok(&x[cols * trim..cols * (full - trim)])
}

/// `x` (of length `full`) without its first and last `trim` samples.
fn trimmed<'a>(field: &str, x: &'a [f64], full: usize, trim: usize) -> Result<&'a [f64], SignalError> {
    check_len(field, x, full)?;
    Ok(&x[trim..full - trim])
}

/// Bin rule of a spectrum with `per_order` bins per shaft order and `nb` bins.
#[derive(Clone, Copy)]
struct Bins {
    per_order: f64,
    nb: usize,
}

impl Bins {
    /// `round(o x per_order)`, if it is a bin of the half spectrum.
    fn of(&self, o: f64) -> Option<usize> {
        let k = (o * self.per_order).round();
        (k >= 0.0 && k < self.nb as f64).then_some(k as usize)
    }
    /// Bins `round(lo x per_order) ..= round(hi x per_order)`, clipped to the spectrum.
    fn band(&self, lo_order: f64, hi_order: f64) -> (usize, usize) {
        let last = (self.nb - 1) as f64;
        let a = (lo_order * self.per_order).round().clamp(0.0, last) as usize;
        let b = (hi_order * self.per_order).round().clamp(0.0, last) as usize;
        (a, b)
    }
}

/// Root-sum-square of `amp` over `k +- w`.
fn window_rss(amp: &[f64], k: usize, w: usize) -> f64 {
    let (a, b) = (k.saturating_sub(w), k.saturating_add(w).min(amp.len() - 1));
    amp[a..=b].iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn zero_window(spec: &mut [Complex64], k: usize, w: usize) {
    let (a, b) = (k.saturating_sub(w), k.saturating_add(w).min(spec.len() - 1));
    spec[a..=b].iter_mut().for_each(|s| *s = Complex64::new(0.0, 0.0));
}

/// Zero every bin outside `lo..=hi`.
fn band_pass(spec: &mut [Complex64], (lo, hi): (usize, usize)) {
    for (k, s) in spec.iter_mut().enumerate() {
        if k < lo || k > hi {
            *s = Complex64::new(0.0, 0.0);
        }
    }
}

/// The largest `d <= 8` dividing the grid length `m` whose decimated grid `m / d` keeps
/// [`PEAK_SAMPLES_PER_PERIOD`] samples per period of the band's top bin `hi` (so that
/// [`band_peak_to_peak`] reads the crest off its samples as it would off the full grid); 1 if
/// none does.
fn crest_decimation(m: usize, hi: usize) -> usize {
    (2..=8).rev().find(|&d| m.is_multiple_of(d) && m / d >= PEAK_SAMPLES_PER_PERIOD * hi.max(1)).unwrap_or(1)
}

/// The residual (length `m`, the grid length `n_revs x samples_per_rev`) from the band's bins
/// `lo..` of the filtered spectrum, as [`ResidualResult::band_spectrum`] holds them: the
/// unnormalised inverse real FFT, zero outside the band. The same transform as the pipeline's
/// (its result is [`ResidualResult::residual`] to the bit).
///
/// # Errors
/// `InvalidParameter` if the band does not fit below the grid's Nyquist bin, `TooLarge` if the
/// grid does not fit in memory.
pub fn residual_from_band(band: &[Complex64], lo: usize, m: usize) -> Result<Vec<f64>, SignalError> {
    let nb = m / 2 + 1;
    if m < 2 || lo + band.len() > nb {
        return Err(invalid(
            "band",
            (lo + band.len()) as f64,
            format!("bins below the Nyquist bin {} of a grid of {m}", nb - 1),
        ));
    }
    // the residual, the spectrum and the transform's halves and scratch: about four grid lengths
    crate::resources::check_memory(
        &format!("a residual of {m} grid points"),
        4.0 * crate::resources::f64_bytes(m as f64),
        "a shorter grid (n_revs x samples_per_rev)",
    )
    .map_err(SignalError::TooLarge)?;
    let mut spec = vec![Complex64::new(0.0, 0.0); nb];
    spec[lo..lo + band.len()].copy_from_slice(band);
    spec[0].im = 0.0;
    if m % 2 == 0 {
        spec[nb - 1].im = 0.0;
    }
    let mut out = crate::resources::zeroed(m);
    let mut planner = RealFftPlanner::new();
    SplitRealFft::new(&mut planner, m)
        .inverse(&mut spec, &mut out)
        .map_err(|e| invalid("ifft", m as f64, format!("realfft: {e}")))?;
    Ok(out)
}

/// Samples per period of a band's highest bin below which [`band_peak_to_peak`] looks for the
/// extremes on a finer grid. On 32 samples per period the sampled crest of a sinusoid is within
/// `1 - cos(pi / 32) = 4.8e-3` of its amplitude (the reach within which every lobe is looked
/// at), and the vertex of the parabola through it and its neighbours within 3.5e-5.
const PEAK_SAMPLES_PER_PERIOD: usize = 32;

/// Margin (of the signal's largest magnitude) by which a lobe's parabola may fall short of the
/// largest and still be refined: twice the parabola's error on 32 samples per period.
const PARABOLA_MARGIN: f64 = 1e-4;

/// At most this many lobes per extreme are refined on the polynomial (the largest parabolas);
/// lobes further down are within [`PARABOLA_MARGIN`] of the crest.
const PEAK_CANDIDATES: usize = 64;

/// Peak-to-peak of a band-limited periodic signal as a function of angle, not of its samples:
/// `x` is the signal on `m = x.len()` equally spaced points of its period and `band` its
/// one-sided bins `lo..=hi` (scaled so that the unnormalised inverse of them gives `x`; zero
/// elsewhere). On a grid of at least [`PEAK_SAMPLES_PER_PERIOD`] samples per period of bin `hi`
/// (the samples themselves, or the same trigonometric polynomial on a finer grid), the lobes
/// whose samples come within the sampling's reach of the largest are taken to their parabola's
/// vertex, and those within [`PARABOLA_MARGIN`] of the largest vertex to the polynomial's own
/// crest by Newton's method. On the samples alone, a residual at orders 40-50 on a grid of 256
/// samples per revolution reads up to 18 % short of its crest-to-trough.
fn band_peak_to_peak(
    x: &[f64],
    band: &[Complex64],
    (lo, hi): (usize, usize),
    planner: &mut RealFftPlanner<f64>,
) -> Result<f64, SignalError> {
    let m = x.len();
    if m < 3 || hi == 0 || band.len() != hi + 1 - lo {
        let (mn, mx) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        return Ok(mx - mn);
    }
    // one-sided weights: a conjugate pair counts twice, the Nyquist bin once
    let weight = |k: usize| if k == 0 || (m.is_multiple_of(2) && k == m / 2) { 1.0 } else { 2.0 };
    let coef: Vec<Complex64> = band.iter().enumerate().map(|(j, c)| c * weight(lo + j)).collect();
    let fine;
    let (y, len) = if m >= PEAK_SAMPLES_PER_PERIOD * hi {
        (x, m)
    } else {
        let m_up = (PEAK_SAMPLES_PER_PERIOD * hi).next_power_of_two();
        let mut spec = vec![Complex64::new(0.0, 0.0); m_up / 2 + 1];
        // the inverse doubles every bin but 0: halve the coefficients' weights back
        for (j, c) in coef.iter().enumerate() {
            spec[lo + j] = if lo + j == 0 { *c } else { c * 0.5 };
        }
        spec[0].im = 0.0;
        let c2r = planner.plan_fft_inverse(m_up);
        let mut v = vec![0.0; m_up];
        c2r.process(&mut spec, &mut v).map_err(|e| invalid("ifft", m_up as f64, format!("realfft: {e}")))?;
        fine = v;
        (&fine[..], m_up)
    };
    // f(s) = sum_k Re(coef_k e^{i w_k s}), w_k = 2 pi k / len, s in samples of `y`, and its
    // first two derivatives
    let eval = |s: f64| -> (f64, f64, f64) {
        let dw = 2.0 * PI / len as f64;
        let step = Complex64::from_polar(1.0, dw * s);
        let mut e = Complex64::from_polar(1.0, dw * s * lo as f64);
        let (mut f, mut f1, mut f2) = (0.0, 0.0, 0.0);
        for (j, c) in coef.iter().enumerate() {
            let w = dw * (lo + j) as f64;
            let z = c * e;
            f += z.re;
            f1 -= w * z.im;
            f2 -= w * w * z.re;
            e *= step;
            if j % 64 == 63 {
                // keep the rotation on the unit circle to rounding
                e = Complex64::from_polar(1.0, dw * s * (lo + j + 1) as f64);
            }
        }
        (f, f1, f2)
    };
    use rayon::prelude::*;
    // (a long residual: both passes below on every core, in chunks)
    const CHUNK: usize = 1 << 16;
    let (mn, mx) = y
        .par_chunks(CHUNK)
        .map(|c| c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v))))
        .reduce(|| (f64::INFINITY, f64::NEG_INFINITY), |a, b| (a.0.min(b.0), a.1.max(b.1)));
    let scale = mx.abs().max(mn.abs());
    let reach = (1.0 - (PI / PEAK_SAMPLES_PER_PERIOD as f64).cos()) * scale;
    let n = y.len();
    // the sampled local extremes within reach of the largest (sign 1: maxima, -1: minima), each
    // at its parabola's vertex, in one pass
    let vertex = |i: usize, sign: f64| -> Option<f64> {
        let (a, b, c) = (sign * y[(i + n - 1) % n], sign * y[i], sign * y[(i + 1) % n]);
        if b < a || b < c {
            return None;
        }
        let curv = a - 2.0 * b + c;
        Some(if curv < 0.0 {
            let d = (0.5 * (a - c) / curv).clamp(-0.5, 0.5);
            b - 0.25 * (a - c) * d
        } else {
            b
        })
    };
    let (cand_max, cand_min): (Vec<(f64, usize)>, Vec<(f64, usize)>) = y
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, c)| {
            let (mut hi, mut lo) = (Vec::new(), Vec::new());
            for (j, &v) in c.iter().enumerate() {
                let i = k * CHUNK + j;
                if v >= mx - reach {
                    if let Some(p) = vertex(i, 1.0) {
                        hi.push((p, i));
                    }
                }
                if v <= mn + reach {
                    if let Some(p) = vertex(i, -1.0) {
                        lo.push((p, i));
                    }
                }
            }
            (hi, lo)
        })
        .reduce(
            || (Vec::new(), Vec::new()),
            |mut a, b| {
                a.0.extend(b.0);
                a.1.extend(b.1);
                a
            },
        );
    // those whose vertex is within the parabola's error of the largest, refined on the
    // polynomial
    let crest = |sign: f64, top: f64, mut cand: Vec<(f64, usize)>| -> f64 {
        let best_parabola = cand.iter().map(|c| c.0).fold(top, f64::max);
        cand.retain(|c| c.0 >= best_parabola - PARABOLA_MARGIN * scale);
        cand.sort_by(|a, b| b.0.total_cmp(&a.0));
        cand.truncate(PEAK_CANDIDATES);
        let mut best = top;
        for &(vp, i) in &cand {
            let mut s = i as f64;
            let mut ok = false;
            for _ in 0..8 {
                let (_, f1, f2) = eval(s);
                if sign * f2 >= 0.0 || f2.is_nan() {
                    break; // not a crest of this sign here
                }
                let ds = (-f1 / f2).clamp(-1.0, 1.0);
                s += ds;
                if ds.abs() < 1e-9 {
                    ok = true;
                    break;
                }
            }
            let v = if ok && (s - i as f64).abs() <= 1.0 { sign * eval(s).0 } else { vp };
            best = best.max(v);
        }
        best
    };
    Ok(crest(1.0, mx, cand_max) + crest(-1.0, -mn, cand_min))
}

/// Lines grouped by bin; bins holding two or more.
fn coincidences_of(mut lines: Vec<(usize, LineKind)>, per_order: f64) -> Vec<Coincidence> {
    lines.sort_by_key(|(k, _)| *k);
    let mut out: Vec<Coincidence> = Vec::new();
    for chunk in lines.chunk_by(|a, b| a.0 == b.0) {
        if chunk.len() >= 2 {
            let bin = chunk[0].0;
            out.push(Coincidence {
                bin,
                order: bin as f64 / per_order,
                lines: chunk.iter().map(|(_, l)| *l).collect(),
            });
        }
    }
    out
}

/// The smallest `d <= 1024` with `d x period` a whole number of revolutions.
fn period_denominator(period: f64) -> Result<usize, SignalError> {
    (1..=1024usize)
        .find(|&d| {
            let x = d as f64 * period;
            (x - x.round()).abs() <= 1e-9 * x.max(1.0) && x.round() >= 1.0
        })
        .ok_or_else(|| invalid("period_revs", period, "a rational number of revolutions a/d with d <= 1024"))
}

/// Revolutions to analyse (None: all whole revolutions) and the period's denominator.
fn window_revs(cfg: &ResidualConfig, theta: &[f64]) -> Result<(Option<usize>, usize), SignalError> {
    let Some(period) = cfg.period_revs else { return Ok((cfg.n_revs, 1)) };
    let den = period_denominator(period)?;
    let whole_periods = |r: f64| {
        let x = r / period;
        ((x - x.round()).abs() <= 1e-9 * x.max(1.0)).then(|| x.round() as usize)
    };
    if let Some(r) = cfg.n_revs {
        return match whole_periods(r as f64) {
            Some(np) if np >= 1 => Ok((Some(r), den)),
            _ => Err(invalid("n_revs", r as f64, format!("a whole multiple of period_revs = {period}"))),
        };
    }
    let n = theta.len();
    if n < 2 {
        return Ok((None, den)); // plan_grid reports the short record
    }
    let revs = ((theta[n - 1] - theta[0]) / (2.0 * std::f64::consts::PI) + 1e-6).floor();
    // largest multiple of `den` periods within the record
    let np = ((revs / period + 1e-9).floor() as usize) / den * den;
    if np == 0 {
        return Err(invalid(
            "period_revs",
            period,
            format!("a period such that the record ({revs} whole revolutions) holds whole periods spanning whole revolutions"),
        ));
    }
    Ok((Some((np as f64 * period).round() as usize), den))
}

struct Comb {
    statistic: Option<f64>,
    lines: usize,
    noise_bins: usize,
    p_value: Option<f64>,
    orders: Vec<f64>,
}

/// Fault-order comb statistic of the module docs on the complex half spectrum `spec` of a
/// record of `m` samples.
#[allow(clippy::too_many_arguments)]
fn comb_statistic(
    spec: &[Complex64],
    m: usize,
    (lo, hi): (usize, usize),
    bins: &Bins,
    fault_order: f64,
    w: usize,
    excluded: &dyn Fn(usize) -> bool,
    sidebands: &[usize],
) -> Comb {
    let nb = spec.len();
    let top = if m.is_multiple_of(2) { nb - 2 } else { nb - 1 }; // no Nyquist bin
    let (lo, hi) = (lo.max(1), hi.min(top));
    let mut comb: Vec<usize> = Vec::new();
    // a comb closer than one bin is no comb (and would take forever to enumerate)
    if fault_order * bins.per_order < 1.0 - 1e-9 {
        return Comb { statistic: None, lines: 0, noise_bins: 0, p_value: None, orders: Vec::new() };
    }
    if lo <= hi {
        for j in 1.. {
            let o = j as f64 * fault_order;
            match bins.of(o) {
                Some(k) if k <= hi => {
                    if k >= lo && !excluded(k) && comb.last() != Some(&k) {
                        comb.push(k);
                    }
                }
                _ => break,
            }
        }
    }
    let near = |set: &[usize], k: usize| set.iter().any(|&c| c.abs_diff(k) <= w);
    let noise: Vec<usize> = if lo <= hi {
        (lo..=hi).filter(|&k| !excluded(k) && !near(&comb, k) && !near(sidebands, k)).collect()
    } else {
        Vec::new()
    };
    let (l, mm) = (comb.len(), noise.len());
    let orders = comb.iter().map(|&k| k as f64 / bins.per_order).collect();
    if l == 0 || mm == 0 {
        return Comb { statistic: None, lines: l, noise_bins: mm, p_value: None, orders };
    }
    let sigma2 = noise.iter().map(|&k| spec[k].norm_sqr()).sum::<f64>() / mm as f64;
    let t = comb.iter().map(|&k| spec[k].norm_sqr()).sum::<f64>() / sigma2;
    let p = f_sf(t / l as f64, 2.0 * l as f64, 2.0 * mm as f64);
    Comb { statistic: Some(t), lines: l, noise_bins: mm, p_value: Some(p), orders }
}

#[cfg(test)]
mod tests {
    use super::{crest_decimation, period_means};

    /// The decimations `fi_without_the_full_residual_is_the_same` (tests/detect.rs) runs
    /// through, and the detection benchmark's (209 revolutions x 5120, band top at bin 10450).
    #[test]
    fn crest_decimation_keeps_32_samples_per_period_of_the_band_top() {
        assert_eq!(crest_decimation(2800, 1000), 1);
        assert_eq!(crest_decimation(81920, 1000), 2);
        assert_eq!(crest_decimation(163840, 1000), 5);
        assert_eq!(crest_decimation(1_070_080, 10_450), 2);
        assert_eq!(crest_decimation(1 << 20, 1000), 8);
    }

    /// Against the means written out sample by sample: an angle whose speed swings by 30 %, with
    /// flat runs (an encoder sampled faster than it counts), over 7.4 periods.
    #[test]
    fn period_means_are_the_means_over_each_whole_period() {
        let n = 10_007;
        let period = 2.0;
        let angle: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                let a = 1.0 + 7.4 * period * (t + 0.05 * (6.0 * t).sin());
                if i % 7 < 2 {
                    (a * 50.0).floor() / 50.0
                } else {
                    a
                }
            })
            .scan(f64::NEG_INFINITY, |m, a| {
                *m = a.max(*m);
                Some(*m)
            })
            .collect();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + 0.01 * i as f64).collect();
        let got = period_means(&x, &angle, period);
        assert_eq!(got.len(), 7);
        for (g, m) in got.iter().enumerate() {
            let members: Vec<f64> = x
                .iter()
                .zip(&angle)
                .filter(|(_, a)| ((*a - angle[0]) / period).floor() as usize == g)
                .map(|(v, _)| *v)
                .collect();
            let want = members.iter().sum::<f64>() / members.len() as f64;
            assert!((m - want).abs() <= 1e-12 * want.abs().max(1.0), "period {g}: {m} vs {want}");
        }
    }
}
