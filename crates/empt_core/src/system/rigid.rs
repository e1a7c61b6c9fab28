//! The rigid-body mode `kappa`: the null space of the stacked deflection rows (free and
//! prescribed DOFs), scaled to 1 on the reference DOF. Every absolute angle is
//! `kappa_i Phi(t) + q_i` (docs/model.md §1).

use super::Element;
use crate::error::ModelError;
use crate::profile::SpeedProfile;
use nalgebra::{DMatrix, DVector};

/// `(kappa, reference DOF, nominal speed profile)` of `n` DOFs joined by `elements`; the
/// train must be connected (one rigid mode) and the reference must turn in it.
pub(super) fn rigid_mode(
    n: usize,
    elements: &[Element],
    reference: Option<(usize, SpeedProfile)>,
) -> Result<(Vec<f64>, usize, SpeedProfile), ModelError> {
    // (padded to square so the full V^T holds the whole null space)
    let mut a = DMatrix::<f64>::zeros(elements.len().max(n), n);
    for (i, e) in elements.iter().enumerate() {
        for &(d, c) in &e.row {
            a[(i, d)] = c;
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.as_ref().ok_or_else(|| ModelError::Connectivity { field: "components".into(), modes: 0 })?;
    let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
    let null: Vec<usize> = (0..n).filter(|&j| svd.singular_values[j] <= 1e-9 * smax.max(1e-300)).collect();
    if null.len() != 1 {
        return Err(ModelError::Connectivity { field: "components".into(), modes: null.len() });
    }
    let (ref_dof, profile) = match reference {
        Some(r) => r,
        None => {
            return Err(ModelError::Parse {
                field: "reference".into(),
                message: "no speed is defined: give a vector-controlled motor, a speed source, or `reference`".into(),
            })
        }
    };
    let kv: DVector<f64> = vt.row(null[0]).transpose();
    if kv[ref_dof].abs() < 1e-12 {
        return Err(ModelError::Connectivity { field: "reference".into(), modes: 1 });
    }
    let mut kappa: Vec<f64> = kv.iter().map(|x| x / kv[ref_dof]).collect();
    // clean rounding of exact kinematic ratios (e.g. 0.25 from 0.24999999999999997)
    for k in kappa.iter_mut() {
        let r = (*k * 1e12).round() / 1e12;
        if (r - *k).abs() < 1e-13 {
            *k = r;
        }
    }
    Ok((kappa, ref_dof, profile))
}
