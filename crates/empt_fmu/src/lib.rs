//! The runtime of every FMU empt exports: the FMI 3.0 co-simulation C API over an
//! [`empt_core::integrate::Session`].
//!
//! One library serves every model: `fmi3InstantiateCoSimulation` reads `config.json` from the
//! FMU's `resources/` folder (the model description JSON, the inputs, the outputs and their value
//! references, the solver options), written with the `modelDescription.xml` by
//! `empt.export_fmu`. `fmi-export`'s `#[derive(FmuModel)]` fixes the variables as the fields of
//! a struct at compile time; an empt FMU's variables are chosen when it is exported, so the C
//! API is written here, by hand (docs/fmi.md).
//!
//! A `doStep(t, h)` applies the inputs set since the last step (each held constant over the
//! step; a change restarts the stepper at `t`), integrates to exactly `t + h` with empt's
//! adaptive stepper and its event location, and samples the outputs there. No function lets a
//! panic cross the C boundary: each runs under `catch_unwind`, and an error is `fmi3Error`
//! with its message sent to the logger callback.

use empt_core::integrate::{channel_info, Input, Method, Session, SimOptions};
use empt_core::model::System;
use empt_core::spec::ModelSpec;
use serde::Deserialize;
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// fmi3Status
pub const OK: i32 = 0;
pub const WARNING: i32 = 1;
pub const ERROR: i32 = 3;
pub const FATAL: i32 = 4;

/// An input of the FMU: a model input and its value reference.
#[derive(Debug, Clone, Deserialize)]
pub struct InputVar {
    pub name: String,
    pub vr: u32,
}

/// An output: a channel and one value reference per column.
#[derive(Debug, Clone, Deserialize)]
pub struct OutputVar {
    pub channel: String,
    pub vrs: Vec<u32>,
}

/// `resources/config.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct Config {
    pub token: String,
    /// the model description (empt's JSON spec)
    pub model: serde_json::Value,
    pub inputs: Vec<InputVar>,
    pub outputs: Vec<OutputVar>,
    /// parameter defaults
    pub rtol: f64,
    pub method: String,
    pub settle: f64,
    /// value references of the parameters and of `time`
    pub vr_time: u32,
    pub vr_rtol: u32,
    pub vr_settle: u32,
    pub vr_method: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

/// One FMU instance, independent of the C layer (tested from Rust).
pub struct Instance {
    cfg: Config,
    /// the model as built (inputs at their model values)
    base: System,
    inputs: Vec<(Input, u32)>,
    /// the present value of each input (set by the master)
    input_values: Vec<f64>,
    /// inputs changed since the last step
    dirty: bool,
    rtol: f64,
    /// the master's tolerance, when it gave one (replaces `rtol`)
    master_tolerance: Option<f64>,
    method: String,
    settle: f64,
    start: f64,
    stop: Option<f64>,
    session: Option<Session>,
    channels: Vec<String>,
    /// output values at the present time, in `cfg.outputs` column order
    out: Vec<f64>,
    phase: Phase,
}

pub(crate) fn err(s: impl std::fmt::Display) -> String {
    s.to_string()
}

impl Instance {
    /// Read `config.json` in `resource_dir` and build the model.
    ///
    /// # Errors
    /// A missing or malformed configuration, a model that does not build, an unknown input
    /// or output, a token that is not the model description's.
    pub fn from_resources(resource_dir: &str, token: Option<&str>) -> Result<Instance, String> {
        let path = std::path::Path::new(resource_dir).join("config.json");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
        let cfg: Config = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if let Some(tok) = token {
            if tok != cfg.token {
                return Err(format!(
                    "instantiationToken {tok:?} is not this FMU's {:?} (modelDescription.xml and resources/ differ)",
                    cfg.token
                ));
            }
        }
        Instance::new(cfg)
    }

    /// Build an instance from its configuration.
    ///
    /// # Errors
    /// As [`Instance::from_resources`].
    pub fn new(cfg: Config) -> Result<Instance, String> {
        let spec = ModelSpec::from_json(&cfg.model.to_string()).map_err(err)?;
        let names: Vec<&str> = spec.components.iter().map(|c| c.name()).collect();
        let base = System::build(&spec).map_err(|e| err(e.with_component_names(&names)))?;
        let mut inputs = vec![];
        for iv in &cfg.inputs {
            inputs.push((Input::find(&base, &iv.name).map_err(err)?, iv.vr));
        }
        let info = channel_info(&base);
        let mut n_out = 0;
        for o in &cfg.outputs {
            let Some(c) = info.iter().find(|c| c.0 == o.channel) else {
                return Err(format!("unknown output channel {:?}", o.channel));
            };
            if c.1 != o.vrs.len() {
                return Err(format!("output {:?} has {} columns, the configuration {}", o.channel, c.1, o.vrs.len()));
            }
            n_out += c.1;
        }
        let input_values = inputs.iter().map(|(i, _)| i.start).collect();
        Ok(Instance {
            rtol: cfg.rtol,
            method: cfg.method.clone(),
            settle: cfg.settle,
            channels: cfg.outputs.iter().map(|o| o.channel.clone()).collect(),
            out: vec![0.0; n_out],
            base,
            inputs,
            input_values,
            dirty: false,
            master_tolerance: None,
            start: 0.0,
            stop: None,
            session: None,
            phase: Phase::Instantiated,
            cfg,
        })
    }

    /// Back to the state just after instantiation.
    pub fn reset(&mut self) {
        self.rtol = self.cfg.rtol;
        self.method = self.cfg.method.clone();
        self.settle = self.cfg.settle;
        self.input_values = self.inputs.iter().map(|(i, _)| i.start).collect();
        self.master_tolerance = None;
        self.session = None;
        self.phase = Phase::Instantiated;
    }

    pub fn enter_initialization(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), String> {
        if self.phase != Phase::Instantiated {
            return Err("fmi3EnterInitializationMode: allowed only after instantiation or reset".into());
        }
        if !start.is_finite() {
            return Err(format!("startTime = {start}: allowed a finite time"));
        }
        self.master_tolerance = tolerance;
        self.start = start;
        self.stop = stop;
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// The solver options the session runs with.
    fn options(&self) -> Result<SimOptions, String> {
        let method = Method::parse(&self.method).map_err(err)?;
        let duration = match self.stop {
            Some(s) if s > self.start => s - self.start,
            _ => 1e5,
        };
        Ok(SimOptions {
            duration: duration.min(1e5),
            fs: 1.0 / duration.min(1e5),
            method,
            rtol: self.master_tolerance.unwrap_or(self.rtol),
            channels: None,
            settle: self.settle,
            ..SimOptions::default()
        })
    }

    /// Build the session with the inputs as set, run the pre-roll to the start time, sample
    /// the outputs.
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        if self.phase != Phase::Initialization {
            return Err("fmi3ExitInitializationMode: allowed only in initialization mode".into());
        }
        let mut sys = self.base.clone();
        for ((input, _), &v) in self.inputs.iter().zip(&self.input_values) {
            input.apply_at_start(&mut sys, v).map_err(err)?;
        }
        let opts = self.options()?;
        let mut s = Session::new(sys, &opts).map_err(err)?;
        if self.start < s.time() {
            return Err(format!(
                "startTime = {}: allowed >= -settle = {} (the run starts at -settle from the operating point)",
                self.start,
                s.time()
            ));
        }
        s.advance_to(self.start).map_err(err)?;
        self.session = Some(s);
        self.dirty = false;
        self.sample()?;
        self.phase = Phase::Step;
        Ok(())
    }

    fn sample(&mut self) -> Result<(), String> {
        if let Some(s) = &self.session {
            self.out = s.values(&self.channels).map_err(err)?;
        }
        Ok(())
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        if self.phase != Phase::Step {
            return Err("fmi3DoStep: allowed only in step mode (after fmi3ExitInitializationMode)".into());
        }
        let Some(s) = self.session.as_mut() else {
            return Err("fmi3DoStep: no session".into());
        };
        if !(h.is_finite() && h >= 0.0) {
            return Err(format!("communicationStepSize = {h}: allowed finite and >= 0"));
        }
        let now = s.time();
        if (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(format!(
                "currentCommunicationPoint = {t}: allowed the FMU's present time {now} (no rollback: canGetAndSetFMUState is false)"
            ));
        }
        if self.dirty {
            for ((input, _), &v) in self.inputs.iter().zip(&self.input_values) {
                s.set_input(&input.name, v).map_err(err)?;
            }
            self.dirty = false;
        }
        s.advance_to(now + h).map_err(err)?;
        self.sample()
    }

    pub fn terminate(&mut self) {
        self.phase = Phase::Terminated;
    }

    /// The present time of the run (the start time before it exists).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.session.as_ref().map_or(self.start, Session::time)
    }

    pub fn set_f64(&mut self, vr: u32, v: f64) -> Result<(), String> {
        if vr == self.cfg.vr_rtol || vr == self.cfg.vr_settle {
            if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                return Err(format!(
                    "parameter (value reference {vr}) is fixed: set it before fmi3ExitInitializationMode"
                ));
            }
            if vr == self.cfg.vr_rtol {
                if !(v.is_finite() && (1e-14..=0.1).contains(&v)) {
                    return Err(format!("rtol = {v}: allowed in [1e-14, 0.1]"));
                }
                self.rtol = v;
            } else {
                if !(v.is_finite() && (0.0..=1e4).contains(&v)) {
                    return Err(format!("settle = {v}: allowed finite, >= 0 and <= 1e4 s"));
                }
                self.settle = v;
            }
            return Ok(());
        }
        if let Some(k) = self.inputs.iter().position(|(_, r)| *r == vr) {
            let input = &self.inputs[k].0;
            // checked now, so that the error names the input where it is set
            input.apply(&mut self.base.clone(), v).map_err(err)?;
            if self.input_values[k] != v {
                self.input_values[k] = v;
                self.dirty = true;
            }
            return Ok(());
        }
        Err(format!("value reference {vr}: not a Float64 parameter or input of this FMU"))
    }

    pub fn get_f64(&mut self, vr: u32) -> Result<f64, String> {
        if vr == self.cfg.vr_time {
            return Ok(self.time());
        }
        if vr == self.cfg.vr_rtol {
            return Ok(self.rtol);
        }
        if vr == self.cfg.vr_settle {
            return Ok(self.settle);
        }
        if let Some(k) = self.inputs.iter().position(|(_, r)| *r == vr) {
            return Ok(self.input_values[k]);
        }
        let mut col = 0;
        for o in &self.cfg.outputs {
            if let Some(j) = o.vrs.iter().position(|&r| r == vr) {
                if self.session.is_none() {
                    // initialization mode: the values at the operating point the run starts from
                    let mut sys = self.base.clone();
                    for ((input, _), &v) in self.inputs.iter().zip(&self.input_values) {
                        input.apply_at_start(&mut sys, v).map_err(err)?;
                    }
                    let s = Session::new(sys, &self.options()?).map_err(err)?;
                    self.out = s.values(&self.channels).map_err(err)?;
                }
                return Ok(self.out[col + j]);
            }
            col += o.vrs.len();
        }
        Err(format!("value reference {vr}: not a Float64 variable of this FMU"))
    }

    pub fn set_string(&mut self, vr: u32, v: &str) -> Result<(), String> {
        if vr != self.cfg.vr_method {
            return Err(format!("value reference {vr}: not a String parameter of this FMU"));
        }
        if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
            return Err("parameter method is fixed: set it before fmi3ExitInitializationMode".into());
        }
        Method::parse(v).map_err(err)?;
        self.method = v.to_string();
        Ok(())
    }

    pub fn get_string(&self, vr: u32) -> Result<&str, String> {
        if vr != self.cfg.vr_method {
            return Err(format!("value reference {vr}: not a String parameter of this FMU"));
        }
        Ok(&self.method)
    }
}

// ---------------------------------------------------------------- the C API

type Logger = Option<unsafe extern "C" fn(*mut c_void, i32, *const c_char, *const c_char)>;
/// FMI 2.0's logger: `(environment, instanceName, status, category, message, ...)`, a printf
/// format (the message is passed with '%' written out, so it formats as itself)
type Logger2 = Option<unsafe extern "C" fn(*mut c_void, *const c_char, i32, *const c_char, *const c_char, ...)>;

/// Where a message goes: the FMI 3.0 or the FMI 2.0 callback.
#[derive(Clone, Copy)]
enum Log {
    V3(Logger),
    V2(Logger2),
}

/// What `fmi3Instance` (and `fmi2Component`) points to.
struct Handle {
    inst: Option<Instance>,
    env: *mut c_void,
    logger: Log,
    name: CString,
    /// `method`, as a C string for fmi3GetString (valid until the next call)
    string: CString,
    log_on: bool,
    /// FMI 2.0: the experiment of fmi2SetupExperiment, used by fmi2EnterInitializationMode
    setup: (Option<f64>, f64, Option<f64>),
}

impl Handle {
    fn new(inst: Option<Instance>, env: *mut c_void, logger: Log, name: &str) -> Handle {
        Handle {
            inst,
            env,
            logger,
            name: CString::new(name.replace('\0', " ")).unwrap_or_default(),
            string: CString::default(),
            log_on: true,
            setup: (None, 0.0, None),
        }
    }

    fn log(&self, status: i32, category: &str, message: &str) {
        let cat = CString::new(category).unwrap_or_default();
        match self.logger {
            Log::V3(Some(f)) => {
                let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
                // SAFETY: the callback and environment are the master's, given at instantiation
                unsafe { f(self.env, status, cat.as_ptr(), msg.as_ptr()) };
            }
            Log::V2(Some(f)) => {
                let msg = CString::new(message.replace('\0', " ").replace('%', " percent")).unwrap_or_default();
                // SAFETY: as above
                unsafe { f(self.env, self.name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) };
            }
            _ => {}
        }
    }
}

fn log_direct(logger: Log, env: *mut c_void, message: &str) {
    Handle::new(None, env, logger, "empt").log(ERROR, "logStatusError", message);
}

/// Run `f` on the instance behind `instance`: a panic or an error is `fmi3Error`, logged.
pub(crate) fn with<F>(instance: *mut c_void, what: &str, f: F) -> i32
where
    F: FnOnce(&mut Handle) -> Result<i32, String>,
{
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null fmi3Instance is the Handle this library allocated
    let h = unsafe { &mut *(instance as *mut Handle) };
    let r = catch_unwind(AssertUnwindSafe(|| f(h)));
    match r {
        Ok(Ok(s)) => s,
        Ok(Err(msg)) => {
            h.log(ERROR, "logStatusError", &format!("{what}: {msg}"));
            ERROR
        }
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
                .unwrap_or_else(|| "internal error".into());
            h.log(FATAL, "logStatusFatal", &format!("{what}: internal error: {msg}"));
            FATAL
        }
    }
}

pub(crate) fn inst(h: &mut Handle) -> Result<&mut Instance, String> {
    h.inst.as_mut().ok_or_else(|| "instance not initialised".to_string())
}

/// # Safety
/// `p` is null or a NUL-terminated string.
pub(crate) unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}

/// # Safety
/// `p` points to `n` values (or n is 0).
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(p, n)
    }
}

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// FMI 3.0 `fmi3InstantiateCoSimulation`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    _instance_name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    _event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const u32,
    _n_required: usize,
    env: *mut c_void,
    logger: Logger,
    _intermediate_update: *mut c_void,
) -> *mut c_void {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let Some(res) = c_str(resource_path) else {
            return Err("resourcePath is missing: the FMU's resources/ folder holds its model".to_string());
        };
        // a file: URI is accepted too (FMI 2.0 habit)
        let res = res.strip_prefix("file://").unwrap_or(res);
        Instance::from_resources(res, c_str(token))
    }));
    match r {
        Ok(Ok(i)) => {
            let mut h = Handle::new(Some(i), env, Log::V3(logger), c_str(_instance_name).unwrap_or("empt"));
            h.log_on = logging_on;
            Box::into_raw(Box::new(h)) as *mut c_void
        }
        Ok(Err(msg)) => {
            log_direct(Log::V3(logger), env, &format!("fmi3InstantiateCoSimulation: {msg}"));
            std::ptr::null_mut()
        }
        Err(_) => {
            log_direct(Log::V3(logger), env, "fmi3InstantiateCoSimulation: internal error");
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `instance` is null or from `fmi3InstantiateCoSimulation`, not yet freed.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
    if !instance.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(instance as *mut Handle))));
    }
}

/// # Safety
/// FMI 3.0.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: *mut c_void,
    logging_on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> i32 {
    with(instance, "fmi3SetDebugLogging", |h| {
        h.log_on = logging_on;
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: *mut c_void,
    tolerance_defined: bool,
    tolerance: f64,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> i32 {
    with(instance, "fmi3EnterInitializationMode", |h| {
        inst(h)?.enter_initialization(tolerance_defined.then_some(tolerance), start, stop_defined.then_some(stop))?;
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> i32 {
    with(instance, "fmi3ExitInitializationMode", |h| {
        inst(h)?.exit_initialization()?;
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: *mut c_void) -> i32 {
    with(instance, "fmi3Terminate", |h| {
        inst(h)?.terminate();
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: *mut c_void) -> i32 {
    with(instance, "fmi3Reset", |h| {
        inst(h)?.reset();
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0: `vrs` and `values` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: *mut c_void,
    vrs: *const u32,
    n_vrs: usize,
    values: *mut f64,
    n: usize,
) -> i32 {
    with(instance, "fmi3GetFloat64", |h| {
        if n_vrs != n {
            return Err(format!("{n_vrs} value references for {n} values (arrays are not used by this FMU)"));
        }
        let vrs = slice(vrs, n_vrs);
        let i = inst(h)?;
        for (k, &vr) in vrs.iter().enumerate() {
            *values.add(k) = i.get_f64(vr)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0: `vrs` and `values` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: *mut c_void,
    vrs: *const u32,
    n_vrs: usize,
    values: *const f64,
    n: usize,
) -> i32 {
    with(instance, "fmi3SetFloat64", |h| {
        if n_vrs != n {
            return Err(format!("{n_vrs} value references for {n} values (arrays are not used by this FMU)"));
        }
        let (vrs, vals) = (slice(vrs, n_vrs), slice(values, n));
        let i = inst(h)?;
        for (&vr, &v) in vrs.iter().zip(vals) {
            i.set_f64(vr, v)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0: `vrs` and `values` hold `n` entries; the strings stay valid until the next call.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: *mut c_void,
    vrs: *const u32,
    n_vrs: usize,
    values: *mut *const c_char,
    n: usize,
) -> i32 {
    with(instance, "fmi3GetString", |h| {
        if n_vrs != n || n > 1 {
            return Err("one String value reference at a time".into());
        }
        for &vr in slice(vrs, n_vrs) {
            let s = inst(h)?.get_string(vr)?.to_string();
            h.string = CString::new(s).map_err(err)?;
            *values = h.string.as_ptr();
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0: `vrs` and `values` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: *mut c_void,
    vrs: *const u32,
    n_vrs: usize,
    values: *const *const c_char,
    n: usize,
) -> i32 {
    with(instance, "fmi3SetString", |h| {
        if n_vrs != n {
            return Err(format!("{n_vrs} value references for {n} values"));
        }
        for (&vr, &p) in slice(vrs, n_vrs).iter().zip(slice(values, n)) {
            let s = c_str(p).ok_or("a null or non-UTF-8 string")?;
            inst(h)?.set_string(vr, s)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 3.0: the output pointers are valid.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: *mut c_void,
    t: f64,
    h_step: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> i32 {
    for p in [event_handling_needed, terminate_simulation, early_return] {
        if !p.is_null() {
            *p = false;
        }
    }
    with(instance, "fmi3DoStep", |h| {
        let i = inst(h)?;
        let r = i.do_step(t, h_step);
        if !last_successful_time.is_null() {
            *last_successful_time = i.time();
        }
        r?;
        Ok(OK)
    })
}

/// A function of the FMI 3.0 API this FMU does not provide (model exchange, scheduled
/// execution, FMU state, derivatives, clocks, other types): `fmi3Error`, logged. Its arguments
/// are not read (the first is the instance for every one of these).
macro_rules! unsupported {
    ($($name:ident),* $(,)?) => {$(
        /// # Safety
        /// FMI 3.0 (not provided by this FMU: returns fmi3Error).
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: *mut c_void) -> i32 {
            with(instance, stringify!($name), |_| {
                Err("not provided by this co-simulation FMU (docs/fmi.md)".into())
            })
        }
    )*};
}

unsupported!(
    fmi3EnterEventMode,
    fmi3GetFloat32,
    fmi3GetInt8,
    fmi3GetUInt8,
    fmi3GetInt16,
    fmi3GetUInt16,
    fmi3GetInt32,
    fmi3GetUInt32,
    fmi3GetInt64,
    fmi3GetUInt64,
    fmi3GetBoolean,
    fmi3GetBinary,
    fmi3GetClock,
    fmi3SetFloat32,
    fmi3SetInt8,
    fmi3SetUInt8,
    fmi3SetInt16,
    fmi3SetUInt16,
    fmi3SetInt32,
    fmi3SetUInt32,
    fmi3SetInt64,
    fmi3SetUInt64,
    fmi3SetBoolean,
    fmi3SetBinary,
    fmi3SetClock,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetVariableDependencies,
    fmi3GetFMUState,
    fmi3SetFMUState,
    fmi3FreeFMUState,
    fmi3SerializedFMUStateSize,
    fmi3SerializeFMUState,
    fmi3DeserializeFMUState,
    fmi3GetDirectionalDerivative,
    fmi3GetAdjointDerivative,
    fmi3EnterConfigurationMode,
    fmi3ExitConfigurationMode,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
    fmi3EvaluateDiscreteStates,
    fmi3UpdateDiscreteStates,
    fmi3EnterContinuousTimeMode,
    fmi3CompletedIntegratorStep,
    fmi3SetTime,
    fmi3SetContinuousStates,
    fmi3GetContinuousStateDerivatives,
    fmi3GetEventIndicators,
    fmi3GetContinuousStates,
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfContinuousStates,
    fmi3EnterStepMode,
    fmi3GetOutputDerivatives,
    fmi3ActivateModelPartition,
);

/// Model exchange and scheduled execution are not provided: instantiation returns NULL.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange() -> *mut c_void {
    std::ptr::null_mut()
}

#[no_mangle]
pub extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
    std::ptr::null_mut()
}

#[allow(dead_code)]
const _STATUS: [i32; 2] = [WARNING, FATAL];

pub mod fmi2;
