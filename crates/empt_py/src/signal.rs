//! Bindings for empt_core::signal and empt_core::freq: conversion and error mapping only.
use crate::errors::to_py;
use empt_core::error::{EmptError, SignalError};
use empt_core::freq;
use empt_core::signal::measure::{self, HarmonicFrame};
use empt_core::signal::order::{self, OrderResampler};
use empt_core::signal::residual::ResidualResult;
use empt_core::signal::{self as sig, AmplitudeSpectrum, Band, Component, Current, Line, ResidualConfig};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pythonize::pythonize;

pub(crate) fn sig_err(e: SignalError) -> PyErr {
    to_py(EmptError::Signal(e))
}

fn invalid(field: &str, value: f64, allowed: &str) -> PyErr {
    sig_err(SignalError::InvalidParameter { field: field.into(), value, allowed: allowed.into() })
}

/// A contiguous 1-D f64 array as an owned Vec (typed error for bad strides).
pub(crate) fn vec1(field: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    a.as_slice()
        .map(empt_core::resources::copied)
        .map_err(|_| invalid(field, f64::NAN, "a C-contiguous 1-D float64 array"))
}

/// The columns of an (n, k) array, k in `allowed_cols`.
fn columns(field: &str, a: &PyReadonlyArray2<'_, f64>, allowed_cols: &[usize]) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    let k = v.ncols();
    if !allowed_cols.contains(&k) {
        return Err(sig_err(SignalError::WrongLength {
            field: format!("{field}.shape[1]"),
            expected: allowed_cols[0],
            found: k,
        }));
    }
    Ok((0..k).map(|j| v.column(j).to_vec()).collect())
}

fn component_of(s: &str) -> PyResult<Component> {
    match s {
        "q" => Ok(Component::Q),
        "d" => Ok(Component::D),
        "magnitude" => Ok(Component::Magnitude),
        _ => Err(invalid("component", f64::NAN, "'q', 'd' or 'magnitude'")),
    }
}

fn one_of(hz: Option<f64>, order: Option<f64>, name: &str, required: bool) -> PyResult<Option<Line>> {
    match (hz, order) {
        (Some(f), None) => Ok(Some(Line::Hz(f))),
        (None, Some(o)) => Ok(Some(Line::Order(o))),
        (None, None) if !required => Ok(None),
        (None, None) => Err(invalid(
            &format!("{name}_frequency_hz"),
            f64::NAN,
            &format!("one of {name}_frequency_hz (Hz at the nominal speed) or {name}_order (shaft order)"),
        )),
        (Some(f), Some(_)) => Err(invalid(
            &format!("{name}_frequency_hz"),
            f,
            &format!("only one of {name}_frequency_hz and {name}_order"),
        )),
    }
}

/// The scalars, `params` and `coincidences` by serde; the arrays as numpy arrays.
fn result_dict<'py>(py: Python<'py>, r: ResidualResult) -> PyResult<Bound<'py, PyDict>> {
    let d = pythonize(py, &r)?.cast_into::<PyDict>()?;
    d.set_item("amplitude", r.amplitude.into_pyarray(py))?;
    d.set_item("filtered_amplitude", r.filtered_amplitude.into_pyarray(py))?;
    d.set_item("residual", r.residual.into_pyarray(py))?;
    d.set_item("band_spectrum", r.band_spectrum.into_pyarray(py))?;
    d.set_item("mesh_amplitudes", r.mesh_amplitudes.into_pyarray(py))?;
    d.set_item("sidebands", r.sidebands.into_pyarray(py))?;
    d.set_item("band_sidebands", r.band_sidebands.into_pyarray(py))?;
    d.set_item("residual_tsa", r.residual_tsa.into_pyarray(py))?;
    d.set_item("comb_orders", r.comb_orders.into_pyarray(py))?;
    d.set_item("period_means", r.period_means.into_pyarray(py))?;
    Ok(d)
}

/// The resonance-residual pipeline, planned once and run on many records.
///
/// One object may be shared between threads: a call finding the planner busy runs on a fresh
/// copy of its configuration (same result, its own buffers) instead of waiting.
#[pyclass(name = "ResonanceResidual", module = "empt._empt", frozen)]
pub struct PyResonanceResidual {
    cfg: ResidualConfig,
    inner: std::sync::Mutex<sig::ResonanceResidual>,
    /// the last run's copy of the angle, reused: writing memory that is already mapped costs a
    /// fraction of a fresh allocation's page faults
    angle: std::sync::Mutex<Vec<f64>>,
}

#[pymethods]
impl PyResonanceResidual {
    #[new]
    #[pyo3(signature = (fs, *, mesh_frequency_hz=None, mesh_order=None, fault_frequency_hz=None, fault_order=None,
        band_hz=(400.0, 500.0), band_center_hz=None, band_half_width_hz=None, machine_harmonics=Vec::new(),
        n_mesh_harmonics=3, zero_width=1, samples_per_rev=None, n_revs=None, nominal_speed_hz=None,
        n_sidebands=3, pole_pairs=2, component="q", period_revs=None, comb_band_hz=None, encoder_counts_per_rev=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        fs: f64,
        mesh_frequency_hz: Option<f64>,
        mesh_order: Option<f64>,
        fault_frequency_hz: Option<f64>,
        fault_order: Option<f64>,
        band_hz: (f64, f64),
        band_center_hz: Option<f64>,
        band_half_width_hz: Option<f64>,
        machine_harmonics: Vec<f64>,
        n_mesh_harmonics: usize,
        zero_width: usize,
        samples_per_rev: Option<usize>,
        n_revs: Option<usize>,
        nominal_speed_hz: Option<f64>,
        n_sidebands: usize,
        pole_pairs: u32,
        component: &str,
        period_revs: Option<f64>,
        comb_band_hz: Option<(f64, f64)>,
        encoder_counts_per_rev: Option<u32>,
    ) -> PyResult<Self> {
        let mesh = one_of(mesh_frequency_hz, mesh_order, "mesh", true)?
            .ok_or_else(|| invalid("mesh_frequency_hz", f64::NAN, "a mesh frequency or order"))?;
        let mut cfg = ResidualConfig::new(fs, mesh);
        cfg.fault = one_of(fault_frequency_hz, fault_order, "fault", false)?;
        cfg.band = match (band_center_hz, band_half_width_hz) {
            (Some(c), Some(h)) => Band::Centered { center_hz: c, half_width_hz: h },
            (None, None) => Band::Hz { lo: band_hz.0, hi: band_hz.1 },
            (Some(c), None) => return Err(invalid("band_half_width_hz", c, "given with band_center_hz")),
            (None, Some(h)) => return Err(invalid("band_center_hz", h, "given with band_half_width_hz")),
        };
        cfg.machine_harmonics = machine_harmonics;
        cfg.n_mesh_harmonics = n_mesh_harmonics;
        cfg.zero_width = zero_width;
        cfg.samples_per_rev = samples_per_rev;
        cfg.n_revs = n_revs;
        cfg.nominal_speed_hz = nominal_speed_hz;
        cfg.n_sidebands = n_sidebands;
        cfg.pole_pairs = pole_pairs;
        cfg.component = component_of(component)?;
        cfg.period_revs = period_revs;
        cfg.comb_band = comb_band_hz.map(|(lo, hi)| Band::Hz { lo, hi });
        cfg.encoder_counts_per_rev = encoder_counts_per_rev;
        // the Python result maps the residual back to time lazily (residual_to_time)
        cfg.map_to_time = false;
        // and makes the full-length residual on first access, from the band's bins (band_residual)
        cfg.keep_residual = false;
        let planner = sig::ResonanceResidual::new(cfg.clone()).map_err(to_py)?;
        Ok(Self { cfg, inner: std::sync::Mutex::new(planner), angle: Default::default() })
    }

    /// Run on `current` ((n, 3) phase currents or (n, 2) dq) and the mechanical `angle` (rad).
    fn run<'py>(
        &self,
        py: Python<'py>,
        current: PyReadonlyArray2<'py, f64>,
        angle: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        // The part that reads the current (the angle's smoothing and the Park transform) runs on
        // numpy's memory while this thread holds the interpreter's lock, so no Python code can
        // change it meanwhile; the rest runs without the lock on the pipeline's own copy of the
        // angle. A C-contiguous (n, 3) or (n, 2) array is read by rows, other layouts by columns.
        let k = current.as_array().ncols();
        // (`as_slice` also accepts a Fortran-ordered array, whose block holds the columns)
        let rows = match current.as_slice() {
            Ok(r) if current.as_array().is_standard_layout() && (k == 3 || k == 2) => Some(r),
            _ => None,
        };
        let cols = if rows.is_some() { Vec::new() } else { columns("current", &current, &[3, 2])? };
        let cur = match (rows, cols.as_slice()) {
            (Some(r), _) if k == 3 => Current::AbcRows(r),
            (Some(r), _) => Current::DqRows(r),
            (None, [a, b, c]) => Current::Abc { a, b, c },
            (None, [d, q]) => Current::Dq { d, q },
            // `columns` admits only 2 or 3 columns; an empty record is a typed error anyway.
            _ => Current::Dq { d: &[], q: &[] },
        };
        let angle = angle.as_slice().map_err(|_| invalid("angle", f64::NAN, "a C-contiguous 1-D float64 array"))?;
        // the planner and the angle's buffer of the last run; busy (another thread) or
        // poisoned (a panic there): a fresh planner and buffer
        let mut planner_held = self.inner.try_lock().ok();
        let mut planner_fresh = None;
        let planner: &mut sig::ResonanceResidual = match planner_held.as_deref_mut() {
            Some(p) => p,
            None => planner_fresh.insert(sig::ResonanceResidual::new(self.cfg.clone()).map_err(to_py)?),
        };
        let mut buf_held = self.angle.try_lock().ok();
        let mut buf_fresh = Vec::new();
        let buf = match buf_held.as_deref_mut() {
            Some(b) => b,
            None => &mut buf_fresh,
        };
        let prepared = planner.prepare(cur, angle).map_err(to_py)?.angle_in(buf);
        let res = py.detach(move || planner.finish(prepared));
        result_dict(py, res.map_err(to_py)?)
    }
}

/// The residual on the angle grid (length `m = n_revs x samples_per_rev`) from the band's bins
/// `lo..` of the filtered spectrum (a result's `band_spectrum`): the pipeline's inverse FFT.
#[pyfunction]
fn band_residual<'py>(
    py: Python<'py>,
    band: PyReadonlyArray1<'py, num_complex::Complex64>,
    lo: usize,
    m: usize,
) -> PyResult<Arr<'py>> {
    let b = band.as_array().to_vec();
    let r = py.detach(|| sig::residual::residual_from_band(&b, lo, m)).map_err(sig_err)?;
    Ok(r.into_pyarray(py))
}

/// The angle-domain residual `r` (on the grid `theta0 + k 2pi/samples_per_rev`, periodic over
/// `n_revs`) at the time samples of `angle`; returns `(first_index, values)`.
#[pyfunction]
fn residual_to_time<'py>(
    py: Python<'py>,
    residual: PyReadonlyArray1<'py, f64>,
    angle: PyReadonlyArray1<'py, f64>,
    theta0: f64,
    samples_per_rev: usize,
    n_revs: usize,
) -> PyResult<(usize, Arr<'py>)> {
    let (r, angle) = (vec1("residual", &residual)?, vec1("angle", &angle)?);
    let expected = samples_per_rev.checked_mul(n_revs).unwrap_or(usize::MAX);
    if samples_per_rev == 0 || r.len() != expected {
        return Err(sig_err(SignalError::WrongLength { field: "residual".into(), expected, found: r.len() }));
    }
    let (i0, v) = py
        .detach(|| -> Result<_, SignalError> {
            let theta = order::angle_from_encoder_counts(&angle)?;
            let grid = order::OrderGrid {
                theta0,
                samples_per_rev,
                n_revs,
                mean_speed_hz: f64::NAN,
                min_speed_hz: f64::NAN,
                max_speed_hz: f64::NAN,
                t_start: 0.0,
                t_end: f64::NAN,
                anti_alias_order: None,
                anti_alias_hz: None,
            };
            Ok(order::angle_to_time(&r, &theta, &grid))
        })
        .map_err(sig_err)?;
    Ok((i0, v.into_pyarray(py)))
}

#[pyfunction]
fn abc_to_dq<'py>(
    py: Python<'py>,
    a: PyReadonlyArray1<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    theta_e: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
    let (a, b, c, t) = (vec1("a", &a)?, vec1("b", &b)?, vec1("c", &c)?, vec1("theta_e", &theta_e)?);
    let (d, q) = py.detach(|| sig::abc_to_dq(&a, &b, &c, &t)).map_err(sig_err)?;
    Ok((d.into_pyarray(py), q.into_pyarray(py)))
}

type Arr<'py> = Bound<'py, numpy::PyArray1<f64>>;

#[pyfunction]
fn dq_to_abc<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray1<'py, f64>,
    theta_e: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>)> {
    let (d, q, t) = (vec1("d", &d)?, vec1("q", &q)?, vec1("theta_e", &theta_e)?);
    let (a, b, c) = py.detach(|| sig::dq_to_abc(&d, &q, &t)).map_err(sig_err)?;
    Ok((a.into_pyarray(py), b.into_pyarray(py), c.into_pyarray(py)))
}

/// `(frequency, 0-pk amplitude)` of a real record sampled at `fs`.
#[pyfunction]
fn amplitude_spectrum<'py>(py: Python<'py>, x: PyReadonlyArray1<'py, f64>, fs: f64) -> PyResult<(Arr<'py>, Arr<'py>)> {
    let x = vec1("x", &x)?;
    let (f, a) =
        py.detach(|| AmplitudeSpectrum::new(x.len()).and_then(|mut p| p.amplitude(&x, fs))).map_err(sig_err)?;
    Ok((f.into_pyarray(py), a.into_pyarray(py)))
}

/// Resample `x` to a uniform grid of the mechanical `angle`; returns `(angle_grid, y, grid)`.
#[pyfunction]
#[pyo3(signature = (x, angle, fs, *, samples_per_rev=None, n_revs=None))]
fn order_resample<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    angle: PyReadonlyArray1<'py, f64>,
    fs: f64,
    samples_per_rev: Option<usize>,
    n_revs: Option<usize>,
) -> PyResult<(Arr<'py>, Arr<'py>, Bound<'py, PyDict>)> {
    let (x, angle) = (vec1("x", &x)?, vec1("angle", &angle)?);
    let (grid, y) = py
        .detach(|| -> Result<_, SignalError> {
            let theta = order::angle_from_encoder_counts(&angle)?;
            let mut rs = OrderResampler::new();
            let grid = rs.plan_grid(&theta, fs, samples_per_rev, n_revs)?;
            let y = rs.resample(&x, &theta, fs, &grid)?;
            Ok((grid, y))
        })
        .map_err(sig_err)?;
    let g = pythonize(py, &grid)?.cast_into::<PyDict>()?;
    g.set_item("usable_order", grid.usable_order(fs))?;
    let dth = grid.dtheta();
    let ang: Vec<f64> = (0..grid.len()).map(|k| grid.theta0 + k as f64 * dth).collect();
    Ok((ang.into_pyarray(py), y.into_pyarray(py), g))
}

#[pyfunction]
#[pyo3(signature = (signal, pulses_per_rev, *, threshold=None))]
fn angle_from_tacho<'py>(
    py: Python<'py>,
    signal: PyReadonlyArray1<'py, f64>,
    pulses_per_rev: usize,
    threshold: Option<f64>,
) -> PyResult<Arr<'py>> {
    let s = vec1("tacho", &signal)?;
    let a = py.detach(|| order::angle_from_tacho(&s, pulses_per_rev, threshold)).map_err(sig_err)?;
    Ok(a.into_pyarray(py))
}

/// Smooth angle from encoder counts (`floor(theta / Delta) Delta`, `Delta = 2 pi / counts_per_rev`).
#[pyfunction]
#[pyo3(signature = (angle, *, counts_per_rev))]
fn angle_from_encoder<'py>(
    py: Python<'py>,
    angle: PyReadonlyArray1<'py, f64>,
    counts_per_rev: u32,
) -> PyResult<Arr<'py>> {
    let a = vec1("angle", &angle)?;
    let s = py.detach(|| order::angle_from_encoder(&a, counts_per_rev)).map_err(sig_err)?;
    Ok(s.into_pyarray(py))
}

#[pyfunction]
fn angle_from_encoder_counts<'py>(py: Python<'py>, angle: PyReadonlyArray1<'py, f64>) -> PyResult<Arr<'py>> {
    let a = vec1("angle", &angle)?;
    let s = py.detach(|| order::angle_from_encoder_counts(&a)).map_err(sig_err)?;
    Ok(s.into_pyarray(py))
}

// ------------------------------------------------------------- realism helpers

#[pyfunction]
#[pyo3(signature = (x, snr_db, *, seed, stream=0))]
fn add_white_noise<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    snr_db: f64,
    seed: u64,
    stream: u64,
) -> PyResult<Arr<'py>> {
    let mut v = vec1("x", &x)?;
    py.detach(|| measure::add_white_noise_inplace(&mut v, snr_db, seed, stream)).map_err(sig_err)?;
    Ok(v.into_pyarray(py))
}

#[pyfunction]
#[pyo3(signature = (x, *, bits, full_scale))]
fn quantize_adc<'py>(py: Python<'py>, x: PyReadonlyArray1<'py, f64>, bits: u32, full_scale: f64) -> PyResult<Arr<'py>> {
    let mut v = vec1("x", &x)?;
    measure::quantize_adc_inplace(&mut v, bits, full_scale).map_err(sig_err)?;
    Ok(v.into_pyarray(py))
}

#[pyfunction]
#[pyo3(signature = (angle, *, ppr))]
fn quantize_encoder<'py>(py: Python<'py>, angle: PyReadonlyArray1<'py, f64>, ppr: u32) -> PyResult<Arr<'py>> {
    let mut v = vec1("angle", &angle)?;
    measure::quantize_encoder_inplace(&mut v, ppr).map_err(sig_err)?;
    Ok(v.into_pyarray(py))
}

/// Add machine harmonics to (n, 3) phase currents; returns the three new phases.
#[pyfunction]
#[pyo3(signature = (current, theta_e, orders, amplitudes, phases, *, frame="dq"))]
fn inject_harmonics<'py>(
    py: Python<'py>,
    current: PyReadonlyArray2<'py, f64>,
    theta_e: PyReadonlyArray1<'py, f64>,
    orders: Vec<f64>,
    amplitudes: Vec<f64>,
    phases: Vec<f64>,
    frame: &str,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>)> {
    let frame = match frame {
        "dq" => HarmonicFrame::Dq,
        "abc" => HarmonicFrame::Abc,
        _ => return Err(invalid("frame", f64::NAN, "'dq' or 'abc'")),
    };
    let mut cols = columns("current", &current, &[3])?;
    let t = vec1("theta_e", &theta_e)?;
    let (mut a, mut b, mut c) = match (cols.pop(), cols.pop(), cols.pop()) {
        (Some(c), Some(b), Some(a)) => (a, b, c),
        _ => return Err(invalid("current", f64::NAN, "an (n, 3) array")),
    };
    py.detach(|| measure::inject_harmonics_inplace(&mut a, &mut b, &mut c, &t, &orders, &amplitudes, &phases, frame))
        .map_err(sig_err)?;
    Ok((a.into_pyarray(py), b.into_pyarray(py), c.into_pyarray(py)))
}

// ------------------------------------------------------------- frequencies

#[pyfunction]
fn spur_mesh_frequency(n_teeth: u32, shaft_hz: f64) -> PyResult<f64> {
    freq::spur_mesh_frequency(n_teeth, shaft_hz).map_err(sig_err)
}

#[pyfunction]
fn planetary_mesh_frequency(n_sun: u32, n_ring: u32, sun_hz: f64) -> PyResult<f64> {
    freq::planetary_mesh_frequency(n_sun, n_ring, sun_hz).map_err(sig_err)
}

#[pyfunction]
fn planetary_frequencies<'py>(
    py: Python<'py>,
    n_sun: u32,
    n_planet: u32,
    n_ring: u32,
    n_planets: u32,
    sun_hz: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let f = freq::planetary_frequencies(n_sun, n_planet, n_ring, n_planets, sun_hz).map_err(sig_err)?;
    Ok(pythonize(py, &f)?)
}

#[pyfunction]
fn bearing_frequencies<'py>(
    py: Python<'py>,
    n_balls: u32,
    ball_diameter: f64,
    pitch_diameter: f64,
    contact_angle: f64,
    shaft_hz: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let f =
        freq::bearing_frequencies(n_balls, ball_diameter, pitch_diameter, contact_angle, shaft_hz).map_err(sig_err)?;
    Ok(pythonize(py, &f)?)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyResonanceResidual>()?;
    m.add_function(wrap_pyfunction!(abc_to_dq, m)?)?;
    m.add_function(wrap_pyfunction!(residual_to_time, m)?)?;
    m.add_function(wrap_pyfunction!(band_residual, m)?)?;
    m.add_function(wrap_pyfunction!(dq_to_abc, m)?)?;
    m.add_function(wrap_pyfunction!(amplitude_spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(order_resample, m)?)?;
    m.add_function(wrap_pyfunction!(angle_from_tacho, m)?)?;
    m.add_function(wrap_pyfunction!(angle_from_encoder_counts, m)?)?;
    m.add_function(wrap_pyfunction!(angle_from_encoder, m)?)?;
    m.add_function(wrap_pyfunction!(add_white_noise, m)?)?;
    m.add_function(wrap_pyfunction!(quantize_adc, m)?)?;
    m.add_function(wrap_pyfunction!(quantize_encoder, m)?)?;
    m.add_function(wrap_pyfunction!(inject_harmonics, m)?)?;
    m.add_function(wrap_pyfunction!(spur_mesh_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(planetary_mesh_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(planetary_frequencies, m)?)?;
    m.add_function(wrap_pyfunction!(bearing_frequencies, m)?)?;
    Ok(())
}
