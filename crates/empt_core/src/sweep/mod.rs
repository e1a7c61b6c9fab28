//! Monte Carlo fault sweeps: many simulations of one power-train with sampled parameters,
//! each reduced to a row of fault indicators, run in parallel and reproducibly.
//!
//! A [`SweepSpec`] holds the base model description, the varied [`Parameter`]s (a path into the
//! description, or into the measurement / detection settings, and a [`Dist`]), the master seed
//! and the per-run settings. A [`Kernel`] validates it once; [`Kernel::run`] executes run `i`:
//!
//! 1. draw the parameters from the run's own stream ([`sample::run_seed`]`(seed, i)`);
//! 2. apply them to a copy of the base description ([`path`]), assemble the [`System`];
//! 3. simulate the measured channels (generator current and rotor angle or encoder);
//! 4. drop the settling time, add seeded sensor noise and ADC quantisation
//!    ([`crate::signal::measure`]);
//! 5. run the [`ResonanceResidual`] pipeline and collect FI, the existing indicator, mesh
//!    and sideband amplitudes and the requested channel statistics.
//!
//! A run that fails (a sampled parameter out of range, a diverging simulation) gives a row with
//! its error; the sweep goes on. [`SweepJob`] runs chunks of runs on a rayon pool in a
//! background thread and hands back each chunk when all of its runs are done.
//!
//! ```
//! use empt_core::sweep::sample::run_seed;
//! // the stream of run 7 is the same whoever runs it
//! assert_eq!(run_seed(42, 7), run_seed(42, 7));
//! assert_ne!(run_seed(42, 7), run_seed(42, 8));
//! ```

pub mod path;
pub mod sample;

use crate::error::{EmptError, ModelError, SignalError};
use crate::integrate::{available_channels, simulate, Method, SimOptions, SimOutput};
use crate::model::System;
use crate::signal::measure::{add_white_noise_inplace, quantize_adc_inplace};
use crate::signal::residual::{Band, Component, Current, Line, ResidualConfig, ResonanceResidual};
use crate::spec::ModelSpec;
pub use sample::{run_seed, Dist};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Errors of a sweep description (raised before any run starts).
#[derive(Debug, Clone, Error, PartialEq)]
pub enum SweepError {
    /// A parameter path does not address the model or the settings.
    #[error("parameter path `{path}`: {message}")]
    Path { path: String, message: String },
    /// A distribution is malformed.
    #[error("parameter `{parameter}`: {message}")]
    Distribution { parameter: String, message: String },
    /// A sweep setting is wrong (or the description cannot be parsed).
    #[error("sweep setting `{field}`: {message}")]
    Setting { field: String, message: String },
    /// The base model itself is invalid.
    #[error("base model: {0}")]
    Base(EmptError),
}

/// One varied parameter.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// Column name in the results (default: the path).
    #[serde(default)]
    pub name: Option<String>,
    /// Where the value goes: a model path (`coupling2.stiffness`,
    /// `stage2.faults[0].stiffness_drop`) or a settings path (`measurement.snr_db`). Without a
    /// path, every sampled value is a table `{path: value, ...}` applied as a whole (a named
    /// operating condition, say).
    #[serde(default)]
    pub path: Option<String>,
    pub dist: Dist,
    /// Round the sample to an integer (tooth index, encoder resolution).
    #[serde(default)]
    pub integer: bool,
}

impl Parameter {
    #[must_use]
    pub fn column(&self) -> String {
        self.name.clone().or_else(|| self.path.clone()).unwrap_or_else(|| "bundle".into())
    }
}

/// Simulation settings of every run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// s
    pub duration: f64,
    /// Hz
    pub fs: f64,
    /// Start-up time dropped before detection (s).
    #[serde(default)]
    pub settle: f64,
    /// Integrator (default `"dopri5"`, as `empt.simulate`).
    #[serde(default = "default_method")]
    pub method: String,
    #[serde(default)]
    pub dt: Option<f64>,
    #[serde(default)]
    pub rtol: Option<f64>,
}

fn default_method() -> String {
    // the core default; galpha fails Newton at testbed condition III (reported)
    "dopri5".into()
}

/// What is measured and how badly.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Measurement {
    /// Machine whose current is measured.
    #[serde(default = "default_machine")]
    pub machine: String,
    /// `"abc"` (phase currents, `X.i_abc`) or `"dq"` (`X.i_d`, `X.i_q`).
    #[serde(default)]
    pub current: CurrentSignal,
    /// `"encoder"` (the quantised `X.encoder` channel) or `"theta"` (exact rotor angle).
    #[serde(default)]
    pub angle: AngleSignal,
    /// White noise on each current column at this SNR (dB, relative to the column's mean
    /// square); none if absent.
    #[serde(default)]
    pub snr_db: Option<f64>,
    /// ADC resolution (bits) and full scale (A); both or neither.
    #[serde(default)]
    pub adc_bits: Option<u32>,
    #[serde(default)]
    pub adc_full_scale: Option<f64>,
}

fn default_machine() -> String {
    "generator".into()
}
/// The current channels a sweep measures.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum CurrentSignal {
    /// phase currents `X.i_abc`
    #[default]
    Abc,
    /// `X.i_d`, `X.i_q`
    Dq,
}

impl CurrentSignal {
    /// The channels of machine `m` it reads.
    #[must_use]
    pub fn channels(self, m: &str) -> Vec<String> {
        match self {
            CurrentSignal::Abc => vec![format!("{m}.i_abc")],
            CurrentSignal::Dq => vec![format!("{m}.i_d"), format!("{m}.i_q")],
        }
    }
}

/// The rotor angle a sweep measures.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AngleSignal {
    /// the quantised `X.encoder` channel
    #[default]
    Encoder,
    /// the exact rotor angle `X.theta`
    Theta,
}

impl AngleSignal {
    /// The channel of machine `m` it reads.
    #[must_use]
    pub fn channel(self, m: &str) -> String {
        match self {
            AngleSignal::Encoder => format!("{m}.encoder"),
            AngleSignal::Theta => format!("{m}.theta"),
        }
    }
}

impl Default for Measurement {
    fn default() -> Self {
        Measurement {
            machine: default_machine(),
            current: CurrentSignal::Abc,
            angle: AngleSignal::Encoder,
            snr_db: None,
            adc_bits: None,
            adc_full_scale: None,
        }
    }
}

/// Resonance-residual settings (docs/detection.md).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    /// Gear stage whose mesh and fault frequencies are used (from the core's getters).
    #[serde(default = "default_stage")]
    pub stage: String,
    #[serde(default = "default_band")]
    pub band_hz: [f64; 2],
    #[serde(default)]
    pub machine_harmonics: Vec<f64>,
    #[serde(default = "three")]
    pub n_mesh_harmonics: usize,
    #[serde(default = "three")]
    pub n_sidebands: usize,
    #[serde(default = "one")]
    pub zero_width: usize,
    /// `"q"`, `"d"` or `"magnitude"`.
    #[serde(default)]
    pub component: Component,
}

fn default_stage() -> String {
    "stage2".into()
}
fn default_band() -> [f64; 2] {
    [400.0, 500.0]
}
fn three() -> usize {
    3
}
fn one() -> usize {
    1
}

impl Default for Detection {
    fn default() -> Self {
        Detection {
            stage: default_stage(),
            band_hz: default_band(),
            machine_harmonics: vec![],
            n_mesh_harmonics: 3,
            n_sidebands: 3,
            zero_width: 1,
            component: Component::Q,
        }
    }
}

/// Statistics of a recorded channel over the settled window.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ChannelStats {
    pub channel: String,
    pub stats: Vec<Stat>,
}

/// A statistic of a recorded channel: `mean`, `std` (population), `rms`, `min`, `max`, `p2p`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Stat {
    Mean,
    Std,
    Rms,
    Min,
    Max,
    P2p,
}

impl Stat {
    /// Its name in a sweep description and in the result columns.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Stat::Mean => "mean",
            Stat::Std => "std",
            Stat::Rms => "rms",
            Stat::Min => "min",
            Stat::Max => "max",
            Stat::P2p => "p2p",
        }
    }
}

/// What each run reports beyond FI and the existing indicator.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// Sideband amplitudes `i f_GM + j f_GF` and `f_centre + j f_GF` (and the mesh amplitudes).
    #[serde(default = "yes")]
    pub sidebands: bool,
    #[serde(default)]
    pub channels: Vec<ChannelStats>,
}

fn yes() -> bool {
    true
}

impl Default for Report {
    fn default() -> Self {
        Report { sidebands: true, channels: vec![] }
    }
}

/// A whole sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The base model description (the schema of [`crate::spec`]).
    pub base: Value,
    #[serde(default)]
    pub parameters: Vec<Parameter>,
    pub runs: u64,
    pub seed: u64,
    pub simulation: SimSettings,
    #[serde(default)]
    pub measurement: Measurement,
    #[serde(default)]
    pub detection: Detection,
    #[serde(default)]
    pub report: Report,
}

/// Why a run failed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunError {
    /// The core error's variant (`InvalidParameter`, `Diverged`, ...) or `Panic`.
    pub kind: String,
    pub message: String,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub index: u64,
    pub seed: u64,
    /// Sampled value of each parameter (NaN when not a number).
    pub values: Vec<f64>,
    /// Index of the value taken for a grid or choice parameter, else -1.
    pub choices: Vec<i64>,
    /// In the order of [`Kernel::indicator_names`]; NaN for a failed run.
    pub indicators: Vec<f64>,
    pub error: Option<RunError>,
    /// Wall-clock time of the run (s).
    pub wall_time: f64,
}

enum Target {
    Model(String),
    Settings(String),
    /// `simulation.duration`, `.fs`, `.settle` or `.rtol`: the record length, rate, start-up
    /// and tolerance of a run
    Simulation(String),
    Bundle,
}

fn target_of(path: &Option<String>) -> Target {
    match path {
        None => Target::Bundle,
        Some(p) if p.starts_with("measurement.") || p.starts_with("detection.") => Target::Settings(p.clone()),
        Some(p) if p.starts_with("simulation.") => Target::Simulation(p.clone()),
        Some(p) => Target::Model(p.clone()),
    }
}

/// Set `simulation.<key>` of a run to `v`: a finite number, > 0 (>= 0 for `settle`), with
/// `settle < duration`.
fn apply_simulation_path(sim: &mut SimSettings, path: &str, v: &Value) -> Result<(), SweepError> {
    let bad = |message: String| SweepError::Path { path: path.to_string(), message };
    let x = v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| bad(format!("{v} is not a finite number")))?;
    match path.strip_prefix("simulation.").unwrap_or(path) {
        "duration" if x > 0.0 => sim.duration = x,
        "fs" if x > 0.0 => sim.fs = x,
        "settle" if x >= 0.0 => sim.settle = x,
        "rtol" if x > 0.0 => sim.rtol = Some(x),
        key @ ("duration" | "fs" | "rtol" | "settle") => {
            return Err(bad(format!("{key} = {x}: allowed > 0 (settle >= 0)")))
        }
        key => return Err(bad(format!("`simulation.{key}` cannot be varied: allowed duration, fs, settle, rtol"))),
    }
    if sim.settle >= sim.duration {
        return Err(bad(format!("settle {} must be below the duration {}", sim.settle, sim.duration)));
    }
    Ok(())
}

fn parse_model(v: &Value) -> Result<ModelSpec, ModelError> {
    serde_path_to_error::deserialize(v)
        .map_err(|e| ModelError::Parse { field: e.path().to_string(), message: e.inner().to_string() })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingsDoc {
    measurement: Measurement,
    detection: Detection,
}

fn parse_settings(v: &Value) -> Result<SettingsDoc, String> {
    serde_path_to_error::deserialize(v).map_err(|e| format!("`{}`: {}", e.path(), e.inner()))
}

/// A validated sweep, ready to run any of its runs on any thread.
#[derive(Debug)]
pub struct Kernel {
    spec: SweepSpec,
    method: Method,
    settings: Value,
    has_settings_params: bool,
    /// grid parameters (index into parameters, number of values), last varies fastest
    grid: Vec<(usize, usize)>,
    grid_size: usize,
    names: Vec<String>,
}

impl Kernel {
    /// Parse and validate a sweep description (JSON).
    ///
    /// # Errors
    /// [`SweepError`] naming the parameter path, distribution or setting at fault, or the base
    /// model's own error.
    pub fn from_json(text: &str) -> Result<Kernel, SweepError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let spec: SweepSpec = serde_path_to_error::deserialize(de)
            .map_err(|e| SweepError::Setting { field: e.path().to_string(), message: e.inner().to_string() })?;
        Kernel::new(spec)
    }

    /// Validate a sweep description.
    ///
    /// # Errors
    /// As [`Kernel::from_json`].
    pub fn new(spec: SweepSpec) -> Result<Kernel, SweepError> {
        let setting = |field: &str, message: String| SweepError::Setting { field: field.to_string(), message };
        let method = Method::parse(&spec.simulation.method).map_err(|e| setting("simulation.method", e.to_string()))?;
        let sim = &spec.simulation;
        if !(sim.settle.is_finite() && sim.settle >= 0.0 && sim.settle < sim.duration) {
            return Err(setting(
                "simulation.settle",
                format!("{} must be in [0, duration = {})", sim.settle, sim.duration),
            ));
        }
        let base_spec = parse_model(&spec.base).map_err(|e| SweepError::Base(e.into()))?;
        let sys = System::build(&base_spec).map_err(|e| SweepError::Base(e.into()))?;
        let settings = serde_json::json!({"measurement": spec.measurement, "detection": spec.detection});
        check_settings(&sys, &spec.measurement, &spec.detection, &spec.report)?;

        let mut names = Vec::new();
        let mut grid = Vec::new();
        let mut has_settings_params = false;
        let mut seen = std::collections::HashSet::new();
        for (k, p) in spec.parameters.iter().enumerate() {
            let col = p.column();
            if !seen.insert(col.clone()) {
                return Err(SweepError::Distribution {
                    parameter: col,
                    message: "two parameters have this name".into(),
                });
            }
            p.dist.validate(&col)?;
            if let Dist::Grid { values } = &p.dist {
                grid.push((k, values.len()));
            }
            // Every representative value must land somewhere the parser accepts.
            for rep in p.dist.representatives() {
                let rep = if p.integer { round_value(&rep) } else { rep };
                match target_of(&p.path) {
                    Target::Model(path) => {
                        let mut m = spec.base.clone();
                        path::apply_model_path(&mut m, &path, &rep)?;
                        if let Err(ModelError::Parse { field, message }) = parse_model(&m) {
                            return Err(SweepError::Path {
                                path,
                                message: format!("the model rejects it at `{field}`: {message}"),
                            });
                        }
                    }
                    Target::Settings(path) => {
                        has_settings_params = true;
                        let mut s = settings.clone();
                        path::apply_settings_path(&mut s, &path, &rep)?;
                        parse_settings(&s).map_err(|message| SweepError::Path { path: path.clone(), message })?;
                    }
                    Target::Simulation(path) => {
                        let mut s = spec.simulation.clone();
                        apply_simulation_path(&mut s, &path, &rep)?;
                    }
                    Target::Bundle => {
                        let mut m = spec.base.clone();
                        let Value::Object(map) = &rep else {
                            return Err(SweepError::Distribution {
                                parameter: col,
                                message: "a parameter without a path takes tables {path: value} as values".into(),
                            });
                        };
                        for (path, v) in map {
                            path::apply_model_path(&mut m, path, v)?;
                        }
                        if let Err(ModelError::Parse { field, message }) = parse_model(&m) {
                            return Err(SweepError::Path {
                                path: col.clone(),
                                message: format!("the model rejects it at `{field}`: {message}"),
                            });
                        }
                    }
                }
            }
            names.push(col);
        }
        let grid_size = grid.iter().map(|g| g.1).product::<usize>().max(1);
        if spec.runs == 0 {
            return Err(setting("runs", "at least one run".into()));
        }
        Ok(Kernel { spec, method, settings, has_settings_params, grid, grid_size, names })
    }

    #[must_use]
    pub fn spec(&self) -> &SweepSpec {
        &self.spec
    }

    /// Parameter column names, in order.
    #[must_use]
    pub fn parameter_names(&self) -> &[String] {
        &self.names
    }

    /// Number of points of the full-factorial grid (1 without grid parameters).
    #[must_use]
    pub fn grid_size(&self) -> usize {
        self.grid_size
    }

    /// Names of the reported quantities, in the order of [`RunRow::indicators`].
    #[must_use]
    pub fn indicator_names(&self) -> Vec<String> {
        let d = &self.spec.detection;
        let mut v: Vec<String> = [
            "fi",
            "fi_existing",
            "peak_to_peak",
            "fault_amplitude",
            "mesh_frequency_hz",
            "fault_frequency_hz",
            "mean_speed_hz",
            "fi_tsa",
            "comb_statistic",
            "comb_p_value",
            "n_periods",
        ]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
        if self.spec.report.sidebands {
            for i in 1..=d.n_mesh_harmonics {
                v.push(format!("mesh_amplitude_{i}"));
            }
            let ns = d.n_sidebands as i64;
            for i in 1..=d.n_mesh_harmonics {
                for j in -ns..=ns {
                    if j != 0 {
                        v.push(format!("sideband_{i}_{j:+}"));
                    }
                }
            }
            for j in -ns..=ns {
                v.push(format!("band_sideband_{j:+}"));
            }
        }
        for c in &self.spec.report.channels {
            for s in &c.stats {
                v.push(format!("{}:{}", c.channel, s.name()));
            }
        }
        v
    }

    /// Execute run `index` (any thread, any order: the result depends on `index` alone).
    /// A failure becomes the row's `error`.
    #[must_use]
    pub fn run(&self, index: u64) -> RunRow {
        self.run_with(index, None)
    }

    /// [`Self::run`], its simulation cancelled (within 50 ms) once `cancel` is set: the row then
    /// has the error kind `"Cancelled"` and must not be stored as a result.
    #[must_use]
    pub fn run_with(&self, index: u64, cancel: Option<&AtomicBool>) -> RunRow {
        let t0 = Instant::now();
        let seed = run_seed(self.spec.seed, index);
        let mut rng = sample::sampling_rng(seed);
        let mut point = (index % self.grid_size as u64) as usize;
        let mut grid_index = vec![0usize; self.spec.parameters.len()];
        for &(k, n) in self.grid.iter().rev() {
            grid_index[k] = point % n;
            point /= n;
        }
        let mut samples = Vec::with_capacity(self.spec.parameters.len());
        let mut values = Vec::with_capacity(samples.capacity());
        let mut choices = Vec::with_capacity(samples.capacity());
        for (k, p) in self.spec.parameters.iter().enumerate() {
            let (v, c) = p.dist.sample(&mut rng, grid_index[k]);
            let v = if p.integer { round_value(&v) } else { v };
            values.push(v.as_f64().unwrap_or(f64::NAN));
            choices.push(c.map_or(-1, |c| c as i64));
            samples.push(v);
        }
        let n_ind = self.indicator_names().len();
        let outcome = catch_unwind(AssertUnwindSafe(|| self.evaluate(seed, &samples, cancel)));
        let (indicators, error) = match outcome {
            Ok(Ok(ind)) => (ind, None),
            Ok(Err(e)) => (vec![f64::NAN; n_ind], Some(e)),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "panic".into());
                (vec![f64::NAN; n_ind], Some(RunError { kind: "Panic".into(), message }))
            }
        };
        RunRow { index, seed, values, choices, indicators, error, wall_time: t0.elapsed().as_secs_f64() }
    }

    fn evaluate(&self, seed: u64, samples: &[Value], cancel: Option<&AtomicBool>) -> Result<Vec<f64>, RunError> {
        let fail = |e: EmptError| RunError { kind: e.kind().into(), message: e.to_string() };
        let path_fail = |e: SweepError| RunError { kind: "Path".into(), message: e.to_string() };
        let mut model = self.spec.base.clone();
        let mut settings = if self.has_settings_params { Some(self.settings.clone()) } else { None };
        let mut sim = self.spec.simulation.clone();
        for (p, v) in self.spec.parameters.iter().zip(samples) {
            match target_of(&p.path) {
                Target::Model(path) => path::apply_model_path(&mut model, &path, v).map_err(path_fail)?,
                Target::Settings(path) => {
                    if let Some(s) = settings.as_mut() {
                        path::apply_settings_path(s, &path, v).map_err(path_fail)?;
                    }
                }
                Target::Simulation(path) => apply_simulation_path(&mut sim, &path, v).map_err(path_fail)?,
                Target::Bundle => {
                    if let Value::Object(map) = v {
                        for (path, x) in map {
                            path::apply_model_path(&mut model, path, x).map_err(path_fail)?;
                        }
                    }
                }
            }
        }
        let parsed;
        let (meas, det) = match &settings {
            Some(s) => {
                parsed = parse_settings(s).map_err(|message| RunError { kind: "Path".into(), message })?;
                (&parsed.measurement, &parsed.detection)
            }
            None => (&self.spec.measurement, &self.spec.detection),
        };
        let spec = parse_model(&model).map_err(|e| fail(e.into()))?;
        let sys = System::build(&spec).map_err(|e| fail(e.into()))?;
        self.measure(&sys, &sim, seed, meas, det, cancel).map_err(fail)
    }

    fn measure(
        &self,
        sys: &System,
        sim: &SimSettings,
        seed: u64,
        meas: &Measurement,
        det: &Detection,
        cancel: Option<&AtomicBool>,
    ) -> Result<Vec<f64>, EmptError> {
        let m = &meas.machine;
        let cur_names = meas.current.channels(m);
        let angle_name = meas.angle.channel(m);
        let mut channels = cur_names.clone();
        channels.push(angle_name.clone());
        for c in &self.spec.report.channels {
            if !channels.contains(&c.channel) {
                channels.push(c.channel.clone());
            }
        }
        let opts = SimOptions {
            duration: sim.duration,
            fs: sim.fs,
            dt: sim.dt,
            method: self.method,
            rtol: sim.rtol.unwrap_or(SimOptions::default().rtol),
            channels: Some(channels),
            // the record starts settled, as `empt.simulate` does by default
            settle: crate::settle::settle_time(sys)?.time,
            ..Default::default()
        };
        let out = simulate(sys, &opts, &mut |_| cancel.is_none_or(|c| !c.load(Ordering::Relaxed)))?;
        let n = out.t.len();
        let start = ((sim.settle * sim.fs) - 1e-9).ceil().max(0.0) as usize;
        let start = start.min(n);
        let col = |out: &SimOutput, name: &str, j: usize| -> Vec<f64> {
            out.get(name).map_or_else(Vec::new, |c| (start..n).map(|k| c.data[k * c.width + j]).collect())
        };
        let mut cur: Vec<Vec<f64>> = match meas.current {
            CurrentSignal::Dq => vec![col(&out, &cur_names[0], 0), col(&out, &cur_names[1], 0)],
            CurrentSignal::Abc => (0..3).map(|j| col(&out, &cur_names[0], j)).collect(),
        };
        let angle = col(&out, &angle_name, 0);
        if let Some(snr) = meas.snr_db {
            for (j, x) in cur.iter_mut().enumerate() {
                add_white_noise_inplace(x, snr, seed, 1 + j as u64)?;
            }
        }
        if let (Some(bits), Some(fsc)) = (meas.adc_bits, meas.adc_full_scale) {
            for x in &mut cur {
                quantize_adc_inplace(x, bits, fsc)?;
            }
        }

        let machine = sys.machines.iter().find(|x| &x.name == m).ok_or_else(|| ModelError::UnknownComponent {
            field: "measurement.machine".into(),
            name: m.clone(),
            known: sys.machines.iter().map(|x| x.name.clone()).collect::<Vec<_>>().join(", "),
        })?;
        let w0 = sys.profile.initial_speed();
        let shaft_hz = (w0 * sys.kappa[machine.dof]).abs() / (2.0 * std::f64::consts::PI);
        let mesh_hz = lookup(&sys.mesh_frequencies_hz(), &det.stage)?;
        let fault_hz = lookup(&sys.stage_fault_frequency_hz(), &det.stage)?;
        // Orders on the measured shaft: right whatever the record's mean speed turns out to be.
        let mut cfg = ResidualConfig::new(sim.fs, Line::Order(mesh_hz / shaft_hz));
        cfg.fault = if fault_hz.is_finite() { Some(Line::Order(fault_hz / shaft_hz)) } else { None };
        cfg.pole_pairs = machine.params.pole_pairs.round() as u32;
        cfg.component = det.component;
        cfg.band = Band::Hz { lo: det.band_hz[0], hi: det.band_hz[1] };
        cfg.machine_harmonics = det.machine_harmonics.clone();
        cfg.n_mesh_harmonics = det.n_mesh_harmonics;
        cfg.n_sidebands = det.n_sidebands;
        cfg.zero_width = det.zero_width;
        cfg.map_to_time = false;
        cfg.keep_residual = false; // a sweep keeps the indicators, not the residual
                                   // an encoder's count staircase is smoothed before resampling, as `resonance_residual`
                                   // does with "auto": resampling the raw staircase buries the mesh lines (FI 10-50 on a
                                   // healthy testbed at 20 kHz against 1e-6 smoothed)
        if meas.angle == AngleSignal::Encoder {
            cfg.encoder_counts_per_rev = Some(machine.encoder_ppr);
        }
        let current = match meas.current {
            CurrentSignal::Dq => Current::Dq { d: &cur[0], q: &cur[1] },
            CurrentSignal::Abc => Current::Abc { a: &cur[0], b: &cur[1], c: &cur[2] },
        };
        // whole periods of the monitored stage (one carrier revolution of a planetary stage); a
        // record shorter than one period is analysed over whole revolutions (n_periods = 0)
        let period_s = lookup(&crate::freq::stage_periods_s(sys), &det.stage)?;
        let mut whole_periods = false;
        let mut result = None;
        if period_s.is_finite() && period_s > 0.0 {
            let mut with_period = cfg.clone();
            with_period.period_revs = Some(period_s * shaft_hz);
            match ResonanceResidual::new(with_period)?.run(current, &angle) {
                Ok(r) => {
                    whole_periods = true;
                    result = Some(r);
                }
                Err(EmptError::Signal(SignalError::InvalidParameter { field, .. })) if field == "period_revs" => {}
                Err(e) => return Err(e),
            }
        }
        let r = match result {
            Some(r) => r,
            None => ResonanceResidual::new(cfg)?.run(current, &angle)?,
        };

        let mut v = vec![
            r.fi,
            r.fi_existing.unwrap_or(f64::NAN),
            r.peak_to_peak,
            r.fault_amplitude.unwrap_or(f64::NAN),
            r.params.mesh_frequency_hz,
            r.params.fault_frequency_hz.unwrap_or(f64::NAN),
            r.params.mean_speed_hz,
            r.fi_tsa,
            r.comb_statistic.unwrap_or(f64::NAN),
            r.comb_p_value.unwrap_or(f64::NAN),
            if whole_periods { r.params.n_periods as f64 } else { 0.0 },
        ];
        if self.spec.report.sidebands {
            v.extend_from_slice(&r.mesh_amplitudes);
            let ns = det.n_sidebands;
            let w = 2 * ns + 1;
            for i in 0..det.n_mesh_harmonics {
                for j in 0..w {
                    if j != ns {
                        v.push(r.sidebands.get(i * w + j).copied().unwrap_or(f64::NAN));
                    }
                }
            }
            for j in 0..w {
                v.push(r.band_sidebands.get(j).copied().unwrap_or(f64::NAN));
            }
        }
        for c in &self.spec.report.channels {
            let x = col(&out, &c.channel, 0);
            for s in &c.stats {
                v.push(stat(&x, *s));
            }
        }
        Ok(v)
    }
}

fn lookup(v: &[(String, f64)], stage: &str) -> Result<f64, ModelError> {
    v.iter().find(|x| x.0 == stage).map(|x| x.1).ok_or_else(|| ModelError::UnknownComponent {
        field: "detection.stage".into(),
        name: stage.into(),
        known: v.iter().map(|x| x.0.clone()).collect::<Vec<_>>().join(", "),
    })
}

fn round_value(v: &Value) -> Value {
    match v.as_f64() {
        Some(x) if v.is_f64() && x.is_finite() => Value::from(x.round() as i64),
        _ => v.clone(),
    }
}

/// A statistic of `x` (first column of a multi-column channel: `mean`, `std` (population),
/// `rms`, `min`, `max`, `p2p`).
#[must_use]
pub fn stat(x: &[f64], s: Stat) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let (mn, mx) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    match s {
        Stat::Mean => mean,
        Stat::Std => (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt(),
        Stat::Rms => (x.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        Stat::Min => mn,
        Stat::Max => mx,
        Stat::P2p => mx - mn,
    }
}

fn check_settings(sys: &System, meas: &Measurement, det: &Detection, report: &Report) -> Result<(), SweepError> {
    let setting = |field: &str, message: String| SweepError::Setting { field: field.to_string(), message };
    if meas.adc_bits.is_some() != meas.adc_full_scale.is_some() {
        return Err(setting("measurement.adc_bits", "give adc_bits and adc_full_scale together".into()));
    }
    let chans = available_channels(sys);
    let m = &meas.machine;
    let need = meas.current.channels(m);
    for c in need.iter().chain(std::iter::once(&meas.angle.channel(m))) {
        if !chans.contains(c) {
            return Err(setting(
                "measurement.machine",
                format!(
                    "the model has no channel `{c}` (machines: {})",
                    sys.machines.iter().map(|x| x.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            ));
        }
    }
    if !sys.stages.iter().any(|s| s.name == det.stage) {
        return Err(setting(
            "detection.stage",
            format!(
                "no gear stage `{}` (stages: {})",
                det.stage,
                sys.stages.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    for (i, c) in report.channels.iter().enumerate() {
        if !chans.contains(&c.channel) {
            return Err(setting(&format!("report.channels[{i}].channel"), format!("no channel `{}`", c.channel)));
        }
    }
    Ok(())
}

/// Run `indices` on a rayon pool of `workers` threads and return the rows in the order of
/// `indices` (synchronous; [`SweepJob`] is the background variant).
///
/// # Errors
/// [`SweepError::Setting`] for `workers == 0` or a pool that cannot be built.
pub fn run_many(kernel: &Kernel, indices: &[u64], workers: usize) -> Result<Vec<RunRow>, SweepError> {
    use rayon::prelude::*;
    let pool = build_pool(workers)?;
    Ok(pool.install(|| indices.par_iter().map(|&i| kernel.run(i)).collect()))
}

fn build_pool(workers: usize) -> Result<rayon::ThreadPool, SweepError> {
    if workers == 0 {
        return Err(SweepError::Setting { field: "workers".into(), message: "at least 1".into() });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .thread_name(|i| format!("empt-sweep-{i}"))
        .build()
        .map_err(|e| SweepError::Setting { field: "workers".into(), message: e.to_string() })
}

struct JobState {
    /// rows of each chunk so far
    partial: BTreeMap<usize, Vec<RunRow>>,
    /// chunks whose every run is done, not yet taken
    finished: Vec<(usize, Vec<RunRow>)>,
    running: bool,
}

/// Chunks of runs executing in the background on a rayon pool.
///
/// Runs are taken in chunk order from a shared counter by `workers` threads, so chunks finish
/// roughly in order and an interruption loses at most the chunks in progress.
pub struct SweepJob {
    state: Arc<(Mutex<JobState>, Condvar)>,
    cancel: Arc<AtomicBool>,
    done: Arc<AtomicUsize>,
    total: usize,
    handle: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl SweepJob {
    /// Start the chunks (lists of run indices) on `workers` threads.
    ///
    /// # Errors
    /// [`SweepError::Setting`] for `workers == 0` or a pool that cannot be built.
    pub fn start(kernel: Arc<Kernel>, chunks: Vec<Vec<u64>>, workers: usize) -> Result<SweepJob, SweepError> {
        let pool = build_pool(workers)?;
        let total: usize = chunks.iter().map(Vec::len).sum();
        let work: Vec<(usize, u64)> =
            chunks.iter().enumerate().flat_map(|(c, ix)| ix.iter().map(move |&i| (c, i))).collect();
        let sizes: Vec<usize> = chunks.iter().map(Vec::len).collect();
        let state = Arc::new((
            Mutex::new(JobState { partial: BTreeMap::new(), finished: Vec::new(), running: true }),
            Condvar::new(),
        ));
        let cancel = Arc::new(AtomicBool::new(false));
        let done = Arc::new(AtomicUsize::new(0));
        // empty chunks are finished at once
        if let Ok(mut st) = state.0.lock() {
            for (c, &n) in sizes.iter().enumerate() {
                if n == 0 {
                    st.finished.push((c, vec![]));
                }
            }
        }
        let (st2, ca2, dn2) = (Arc::clone(&state), Arc::clone(&cancel), Arc::clone(&done));
        let handle = std::thread::spawn(move || {
            let next = AtomicUsize::new(0);
            pool.scope(|s| {
                for _ in 0..workers {
                    s.spawn(|_| loop {
                        if ca2.load(Ordering::Relaxed) {
                            break;
                        }
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&(c, i)) = work.get(k) else { break };
                        let row = kernel.run_with(i, Some(&ca2));
                        if ca2.load(Ordering::Relaxed) && row.error.as_ref().is_some_and(|e| e.kind == "Cancelled") {
                            // an interrupted run is not a result: its chunk stays unfinished
                            break;
                        }
                        dn2.fetch_add(1, Ordering::Relaxed);
                        let (lock, cv) = &*st2;
                        if let Ok(mut st) = lock.lock() {
                            let rows = st.partial.entry(c).or_default();
                            rows.push(row);
                            if rows.len() == sizes[c] {
                                let mut rows = st.partial.remove(&c).unwrap_or_default();
                                rows.sort_by_key(|r| r.index);
                                st.finished.push((c, rows));
                            }
                        }
                        cv.notify_all();
                    });
                }
            });
            let (lock, cv) = &*st2;
            if let Ok(mut st) = lock.lock() {
                st.running = false;
            }
            cv.notify_all();
        });
        Ok(SweepJob { state, cancel, done, total, handle: Mutex::new(Some(handle)) })
    }

    /// Runs finished so far, and in all.
    #[must_use]
    pub fn progress(&self) -> (usize, usize) {
        (self.done.load(Ordering::Relaxed), self.total)
    }

    /// Stop taking new runs; runs in progress stop within 50 ms and are not stored.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Wait until a chunk is ready or the job ends, at most `timeout`. True while running.
    pub fn wait(&self, timeout: Duration) -> bool {
        let (lock, cv) = &*self.state;
        let Ok(st) = lock.lock() else { return false };
        if !st.finished.is_empty() || !st.running {
            return st.running;
        }
        match cv.wait_timeout(st, timeout) {
            Ok((st, _)) => st.running,
            Err(_) => false,
        }
    }

    /// Block until every run is done (or the job was cancelled and the runs in progress ended).
    pub fn wait_all(&self) {
        if let Ok(mut h) = self.handle.lock() {
            if let Some(h) = h.take() {
                let _ = h.join();
            }
        }
    }

    /// Chunks completed since the last call: (chunk number, rows sorted by run index).
    #[must_use]
    pub fn take_finished(&self) -> Vec<(usize, Vec<RunRow>)> {
        let (lock, _) = &*self.state;
        match lock.lock() {
            Ok(mut st) => std::mem::take(&mut st.finished),
            Err(_) => vec![],
        }
    }

    /// Whether the background thread is still running.
    #[must_use]
    pub fn running(&self) -> bool {
        let (lock, _) = &*self.state;
        lock.lock().map(|s| s.running).unwrap_or(false)
    }
}

impl Drop for SweepJob {
    fn drop(&mut self) {
        self.cancel();
        self.wait_all();
    }
}
