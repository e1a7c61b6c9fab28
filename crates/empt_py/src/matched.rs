//! Bindings for empt_core::signal::matched: conversion only.
use crate::signal::{sig_err, vec1};
use empt_core::signal::matched::MatchedFilter;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

/// The matched filter planned once: template `faulty - healthy` on one grid.
#[pyclass(name = "MatchedFilter", module = "empt._empt", frozen)]
pub struct PyMatchedFilter {
    inner: MatchedFilter,
}

#[pymethods]
impl PyMatchedFilter {
    #[new]
    #[pyo3(signature = (healthy, faulty, segments=1))]
    fn new(healthy: PyReadonlyArray1<'_, f64>, faulty: PyReadonlyArray1<'_, f64>, segments: usize) -> PyResult<Self> {
        let h = vec1("healthy", &healthy)?;
        let c = vec1("faulty", &faulty)?;
        Ok(Self { inner: MatchedFilter::with_segments(&h, &c, segments).map_err(sig_err)? })
    }

    /// `(fraction, statistic, sigma, d_prime)` for a record on the template's grid.
    fn apply(&self, py: Python<'_>, record: PyReadonlyArray1<'_, f64>) -> PyResult<(f64, f64, f64, f64)> {
        let y = vec1("record", &record)?;
        let r = py.detach(|| self.inner.apply(&y)).map_err(sig_err)?;
        Ok((r.fraction, r.statistic, r.sigma, r.d_prime))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMatchedFilter>()?;
    Ok(())
}
