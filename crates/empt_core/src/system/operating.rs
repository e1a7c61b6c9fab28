//! The steady operating point as assembly needs it: the rigid-mode power balance of the
//! external torques at the initial nominal speed, and torque sources given as `null` set to
//! balance it. (The full steady state a run starts from is [`crate::integrate::initial_state`].)

use super::{MachineDrive, System};
use crate::error::ModelError;

impl System {
    /// Torque sources given as `null` balance the rigid-mode load at the operating point.
    pub(super) fn balance_torque_sources(&mut self) -> Result<(), ModelError> {
        let open: Vec<usize> = self
            .machines
            .iter()
            .enumerate()
            .filter(|(_, m)| matches!(m.drive, MachineDrive::TorqueSource { torque } if torque.is_nan()))
            .map(|(i, _)| i)
            .collect();
        if open.is_empty() {
            return Ok(());
        }
        if open.len() > 1 {
            return Err(ModelError::SteadyState { message: "more than one torque source to balance".into() });
        }
        let mut tmp = self.clone();
        if let MachineDrive::TorqueSource { torque } = &mut tmp.machines[open[0]].drive {
            *torque = 0.0;
        }
        let gen = tmp.rigid_load_power_coefficient();
        let d = self.machines[open[0]].dof;
        if let MachineDrive::TorqueSource { torque } = &mut self.machines[open[0]].drive {
            *torque = -gen / self.kappa[d];
        }
        Ok(())
    }

    /// `sum kappa_i T_i` of all external torques except speed-controlled motors, at the steady
    /// operating point (rigid rotation at the initial nominal speed).
    #[must_use]
    pub fn rigid_load_power_coefficient(&self) -> f64 {
        let w0 = self.profile.initial_speed();
        let mut s = 0.0;
        for m in &self.machines {
            let w = w0 * self.kappa[m.dof];
            let t = match m.drive {
                MachineDrive::Resistive { resistance } => m.params.resistive_steady_torque(resistance, w),
                MachineDrive::TorqueSource { torque } => torque,
                MachineDrive::VectorControl { .. } | MachineDrive::Engine { .. } => 0.0,
            };
            s += self.kappa[m.dof] * t;
        }
        for d in &self.drags {
            s -= self.kappa[d.dof] * d.model.torque(w0 * self.kappa[d.dof]);
        }
        for t in &self.torques {
            s += self.kappa[t.dof] * t.mean;
        }
        s
    }
}
