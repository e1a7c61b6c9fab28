//! The steady operating point a run starts from: rigid rotation at the initial nominal speed,
//! static element deflections under the steady load, machine fluxes and controller states in
//! steady state.

use crate::dynamics::Dynamics;
use crate::error::ModelError;
use crate::system::{MachineDrive, System};
use nalgebra::DVector;

/// Steady operating point: rigid rotation at the initial nominal speed, static element
/// deflections under the steady load, machine fluxes and controller states in steady state.
///
/// # Errors
/// [`ModelError::SteadyState`] if the static problem has no solution.
pub fn initial_state(sys: &System) -> Result<Vec<f64>, ModelError> {
    let nf = sys.n_free;
    let mut y = vec![0.0; sys.n_states];
    let w0 = sys.profile.initial_speed();
    let mut torque = vec![0.0; sys.dofs.len()];
    // load torques; the (first) speed-controlled motor balances them
    let balance = sys.rigid_load_power_coefficient();
    let vc: Vec<usize> = sys
        .machines
        .iter()
        .enumerate()
        .filter(|(_, m)| matches!(m.drive, MachineDrive::VectorControl { .. } | MachineDrive::Engine { .. }))
        .map(|(i, _)| i)
        .collect();
    let reference_prescribed = sys.dofs[sys.reference].prescribed.is_some();
    if vc.len() > 1 {
        return Err(ModelError::SteadyState { message: "more than one speed-controlled machine".into() });
    }
    if vc.is_empty() && !reference_prescribed && balance.abs() > 1e-9 {
        return Err(ModelError::SteadyState {
            message: format!("external torques do not balance at the operating point (net power coefficient {balance:.4} N.m): add a speed-controlled motor, a speed source, or a balancing torque source (torque = null)"),
        });
    }
    for (mi, m) in sys.machines.iter().enumerate() {
        let w = w0 * sys.kappa[m.dof];
        let s = m.state;
        let p = &m.params;
        match m.drive {
            MachineDrive::Resistive { resistance } => {
                let (i_d, i_q) = p.resistive_steady_currents(resistance, w);
                y[s] = p.ld * i_d + p.flux;
                y[s + 1] = p.lq * i_q;
                torque[m.dof] += p.torque(i_d, i_q);
            }
            MachineDrive::TorqueSource { torque: t } => torque[m.dof] += t,
            MachineDrive::Engine { gain, friction, .. } => {
                // the engine balances the load; its friction adds to what it must produce
                let t_m = -balance / sys.kappa[m.dof];
                let t_eng = t_m + friction * w;
                y[s] = t_eng;
                y[s + 1] = t_eng;
                y[s + 2] = t_eng / gain;
                torque[m.dof] += t_m;
            }
            MachineDrive::VectorControl { .. } => {
                let _ = mi;
                let t_m = -balance / sys.kappa[m.dof];
                let i_q = t_m / (1.5 * p.pole_pairs * p.flux);
                if let MachineDrive::VectorControl { v_max, .. } = m.drive {
                    // steady voltage with i_d = 0: v_d = -w_r L_q i_q, v_q = r_s i_q + w_r lambda_f
                    let wr = p.pole_pairs * w;
                    let v = (wr * p.lq * i_q).hypot(p.rs * i_q + wr * p.flux);
                    if v > v_max * (1.0 + 1e-9) {
                        return Err(ModelError::SteadyState {
                            message: format!(
                                "{}: the operating point needs {v:.1} V peak phase voltage with i_d = 0, above drive.v_max = {v_max} V; raise `{}.drive.v_max`",
                                m.name, m.name
                            ),
                        });
                    }
                }
                y[s] = p.flux;
                y[s + 1] = p.lq * i_q;
                y[s + 2] = i_q;
                y[s + 3] = 0.0;
                y[s + 4] = p.rs * i_q;
                torque[m.dof] += t_m;
            }
        }
    }
    for d in &sys.drags {
        torque[d.dof] -= d.model.torque(w0 * sys.kappa[d.dof]);
    }
    for t in &sys.torques {
        torque[t.dof] += t.mean;
    }
    // static deflections: K(t=0 states) q = T (+ transmission-error and backlash offsets);
    // minimum-norm solution (orthogonal to the rigid mode); contact sides found by iteration
    let mut dynm = Dynamics::new(sys);
    dynm.set_modes(0.0, &y);
    let mut contact: Vec<i8> = sys.elements.iter().map(|e| if e.half_backlash > 0.0 { 1 } else { 1 }).collect();
    let phi0 = sys.profile.angle(0.0);
    let mut q = DVector::zeros(nf);
    for _iter in 0..8 {
        let kel: Vec<f64> = (0..sys.elements.len())
            .map(|e| if sys.elements[e].half_backlash > 0.0 && contact[e] == 0 { 0.0 } else { dynm.stiffness()[e] })
            .collect();
        let k = sys.stiffness_with(&kel);
        let mut rhs = DVector::from_iterator(nf, torque.iter().take(nf).copied());
        for (e, el) in sys.elements.iter().enumerate() {
            let mut off: f64 = el.te.iter().map(|te| te.amplitude * (te.rate * phi0 + te.phase).sin()).sum();
            if el.half_backlash > 0.0 {
                off += contact[e] as f64 * el.half_backlash;
            }
            for &(j, c) in &el.row {
                if j < nf {
                    rhs[j] += kel[e] * off * c;
                }
            }
        }
        let svd = k.svd(true, true);
        let smax = svd.singular_values.max();
        q = svd
            .solve(&rhs, 1e-10 * smax.max(1e-300))
            .map_err(|e| ModelError::SteadyState { message: format!("static deflection: {e}") })?;
        // update backlash contact sides from the deflections
        let mut changed = false;
        for (e, el) in sys.elements.iter().enumerate() {
            if el.half_backlash <= 0.0 {
                continue;
            }
            let d: f64 = el.row.iter().filter(|(j, _)| *j < nf).map(|&(j, c)| c * q[j]).sum();
            let new = if d > el.half_backlash + 1e-15 {
                1
            } else if d < -el.half_backlash - 1e-15 {
                -1
            } else {
                0
            };
            if new != contact[e] {
                contact[e] = new;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // keep the reference DOF at zero deviation (a rigid shift changes no deflection)
    if sys.reference < nf {
        let shift = q[sys.reference];
        for i in 0..nf {
            q[i] -= shift * sys.kappa[i];
        }
    }
    y[..nf].copy_from_slice(q.as_slice());
    // prescribed DOFs start with their prescribed speed fluctuation
    Ok(y)
}
