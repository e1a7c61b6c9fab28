//! Bindings for empt_core::sweep: a validated sweep kernel and its background job.
//! Conversion only: the runs execute in Rust threads that never touch Python objects.
use crate::errors::to_py;
use empt_core::sweep::{run_many, Kernel, RunRow, SweepError, SweepJob};
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::Arc;
use std::time::Duration;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySweepKernel>()?;
    m.add_class::<PySweepJob>()?;
    m.add_function(wrap_pyfunction!(sweep_run_seed, m)?)?;
    m.add_function(wrap_pyfunction!(exclusive_fields, m)?)?;
    Ok(())
}

/// A sweep-description error as its `empt.sweep` exception (a `ValueError`).
fn sweep_err(e: SweepError) -> PyErr {
    let (class, kw): (&str, Vec<(&str, String)>) = match &e {
        SweepError::Path { path, message } => {
            ("SweepPathError", vec![("field", path.clone()), ("detail", message.clone())])
        }
        SweepError::Distribution { parameter, message } => {
            ("SweepDistributionError", vec![("field", parameter.clone()), ("detail", message.clone())])
        }
        SweepError::Setting { field, message } => {
            ("SweepSettingError", vec![("field", field.clone()), ("detail", message.clone())])
        }
        SweepError::Base(inner) => return to_py(inner.clone()),
    };
    Python::attach(|py| -> PyErr {
        let build = || -> PyResult<PyErr> {
            let d = PyDict::new(py);
            for (k, v) in &kw {
                d.set_item(k, v)?;
            }
            let cls = py.import("empt.sweep")?.getattr(class)?;
            Ok(PyErr::from_value(cls.call((e.to_string(),), Some(&d))?))
        };
        build().unwrap_or_else(|err| err)
    })
}

/// Rows as column arrays: `run`, `seed`, `values` (n, n_params), `choices` (n, n_params),
/// `indicators` (n, n_indicators), `status`, `error_type`, `error_message`, `wall_time`.
fn rows_dict<'py>(py: Python<'py>, rows: Vec<RunRow>, n_params: usize, n_ind: usize) -> PyResult<Bound<'py, PyDict>> {
    let n = rows.len();
    let mut run = Vec::with_capacity(n);
    let mut seed = Vec::with_capacity(n);
    let mut values = Vec::with_capacity(n * n_params);
    let mut choices = Vec::with_capacity(n * n_params);
    let mut ind = Vec::with_capacity(n * n_ind);
    let mut wall = Vec::with_capacity(n);
    let status = PyList::empty(py);
    let etype = PyList::empty(py);
    let emsg = PyList::empty(py);
    for r in rows {
        run.push(r.index);
        seed.push(r.seed);
        values.extend(r.values.iter().copied().chain(std::iter::repeat(f64::NAN)).take(n_params));
        choices.extend(r.choices.iter().copied().chain(std::iter::repeat(-1)).take(n_params));
        ind.extend(r.indicators.iter().copied().chain(std::iter::repeat(f64::NAN)).take(n_ind));
        wall.push(r.wall_time);
        match r.error {
            None => {
                status.append("ok")?;
                etype.append(py.None())?;
                emsg.append(py.None())?;
            }
            Some(e) => {
                status.append("error")?;
                etype.append(e.kind)?;
                emsg.append(e.message)?;
            }
        }
    }
    let shape_err = |e: numpy::ndarray::ShapeError| pyo3::exceptions::PyValueError::new_err(e.to_string());
    let d = PyDict::new(py);
    d.set_item("run", run.into_pyarray(py))?;
    d.set_item("seed", seed.into_pyarray(py))?;
    d.set_item("values", Array2::from_shape_vec((n, n_params), values).map_err(shape_err)?.into_pyarray(py))?;
    d.set_item("choices", Array2::from_shape_vec((n, n_params), choices).map_err(shape_err)?.into_pyarray(py))?;
    d.set_item("indicators", Array2::from_shape_vec((n, n_ind), ind).map_err(shape_err)?.into_pyarray(py))?;
    d.set_item("status", status)?;
    d.set_item("error_type", etype)?;
    d.set_item("error_message", emsg)?;
    d.set_item("wall_time", wall.into_pyarray(py))?;
    Ok(d)
}

/// A validated sweep description (JSON in the schema of `empt_core::sweep::SweepSpec`).
#[pyclass(name = "SweepKernel", module = "empt._empt", frozen)]
pub struct PySweepKernel {
    inner: Arc<Kernel>,
}

#[pymethods]
impl PySweepKernel {
    #[new]
    fn new(py: Python<'_>, spec_json: &str) -> PyResult<Self> {
        let k = py.detach(|| Kernel::from_json(spec_json)).map_err(sweep_err)?;
        Ok(Self { inner: Arc::new(k) })
    }

    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.inner.parameter_names().to_vec()
    }

    #[getter]
    fn indicator_names(&self) -> Vec<String> {
        self.inner.indicator_names()
    }

    #[getter]
    fn grid_size(&self) -> usize {
        self.inner.grid_size()
    }

    #[getter]
    fn runs(&self) -> u64 {
        self.inner.spec().runs
    }

    /// Run `indices` on `workers` threads (GIL released) and return the rows' columns.
    #[pyo3(signature = (indices, workers=1))]
    fn run_chunk<'py>(&self, py: Python<'py>, indices: Vec<u64>, workers: usize) -> PyResult<Bound<'py, PyDict>> {
        let k = Arc::clone(&self.inner);
        let rows = py.detach(move || run_many(&k, &indices, workers)).map_err(sweep_err)?;
        rows_dict(py, rows, self.inner.parameter_names().len(), self.inner.indicator_names().len())
    }

    /// Start `chunks` (lists of run indices) in the background on `workers` threads.
    fn start(&self, chunks: Vec<Vec<u64>>, workers: usize) -> PyResult<PySweepJob> {
        let job = SweepJob::start(Arc::clone(&self.inner), chunks, workers).map_err(sweep_err)?;
        Ok(PySweepJob { job, n_params: self.inner.parameter_names().len(), n_ind: self.inner.indicator_names().len() })
    }
}

/// Chunks running in the background (see `SweepKernel.start`).
#[pyclass(name = "SweepJob", module = "empt._empt", frozen)]
pub struct PySweepJob {
    job: SweepJob,
    n_params: usize,
    n_ind: usize,
}

#[pymethods]
impl PySweepJob {
    /// Wait (GIL released) until a chunk is ready or the job ends, at most `timeout` s;
    /// returns whether the job is still running.
    fn wait(&self, py: Python<'_>, timeout: f64) -> bool {
        let t = Duration::from_secs_f64(timeout.clamp(0.0, 3600.0));
        py.detach(|| self.job.wait(t))
    }

    /// Chunks completed since the last call: list of (chunk number, columns dict).
    fn take_finished<'py>(&self, py: Python<'py>) -> PyResult<Vec<(usize, Bound<'py, PyDict>)>> {
        self.job
            .take_finished()
            .into_iter()
            .map(|(c, rows)| Ok((c, rows_dict(py, rows, self.n_params, self.n_ind)?)))
            .collect()
    }

    /// (runs done, runs in all).
    fn progress(&self) -> (usize, usize) {
        self.job.progress()
    }

    #[getter]
    fn running(&self) -> bool {
        self.job.running()
    }

    /// Take no new runs; those in progress stop within 50 ms (and are not stored).
    fn cancel(&self) {
        self.job.cancel();
    }

    /// Block (GIL released) until the worker threads have ended.
    fn join(&self, py: Python<'_>) {
        py.detach(|| self.job.wait_all());
    }
}

/// The core's exclusive alternatives: `{kind or type: [[field, ...], ...]}` (setting one field
/// of a group removes the others), for `Model.with_overrides`.
#[pyfunction]
fn exclusive_fields() -> std::collections::BTreeMap<&'static str, Vec<Vec<&'static str>>> {
    let mut out: std::collections::BTreeMap<&'static str, Vec<Vec<&'static str>>> = Default::default();
    for (tag, group) in empt_core::sweep::path::EXCLUSIVE {
        out.entry(*tag).or_default().push(group.to_vec());
    }
    out
}

/// The seed of run `index` of a sweep with master seed `seed` (SplitMix64 of both).
#[pyfunction]
fn sweep_run_seed(seed: u64, index: u64) -> u64 {
    empt_core::sweep::run_seed(seed, index)
}
