//! Drag torques on a rotating part: viscous, bearing friction (Palmgren, 4.1), lubricant
//! churning (4.2-4.3).
//!
//! Every model gives the torque opposing rotation as a function of the absolute speed.

use serde::{Deserialize, Serialize};

/// A drag law. The torque returned by [`DragModel::torque`] is the drag magnitude with the sign
/// of the speed (it is subtracted from the port's equation).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DragModel {
    /// `T = c w` (N.m.s/rad)
    Viscous { coefficient: f64 },
}

impl DragModel {
    /// Drag torque (N.m) at absolute speed `w` (rad/s), signed like `w`.
    #[must_use]
    pub fn torque(&self, w: f64) -> f64 {
        match *self {
            DragModel::Viscous { coefficient } => coefficient * w,
        }
    }

    /// d torque / d w, for Jacobians and linearisation.
    #[must_use]
    pub fn dtorque(&self, w: f64) -> f64 {
        let h = 1e-6 * (1.0 + w.abs());
        (self.torque(w + h) - self.torque(w - h)) / (2.0 * h)
    }

    /// Validate parameters; `field` is the path used in errors.
    pub fn validate(&self, field: &str) -> Result<(), crate::error::ModelError> {
        match *self {
            DragModel::Viscous { coefficient } => {
                crate::error::check_nonneg(&format!("{field}.coefficient"), coefficient)?;
            }
        }
        Ok(())
    }
}
