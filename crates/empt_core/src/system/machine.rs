//! The energy sources and sinks of the assembled system: machines with their drives, external
//! torque inputs and drags.

use crate::drag::DragModel;
use crate::pmsm::PmsmParams;
use crate::profile::SpeedProfile;

/// How a machine is driven.
#[derive(Debug, Clone)]
pub enum MachineDrive {
    VectorControl {
        profile: SpeedProfile,
        speed_kp: f64,
        speed_ki: f64,
        kp_d: f64,
        ki_d: f64,
        kp_q: f64,
        ki_q: f64,
        v_max: f64,
    },
    TorqueSource {
        torque: f64,
    },
    Resistive {
        resistance: f64,
    },
    /// diesel engine (2.1-2.2); states: lagged torque, Pade state, governor integral
    Engine {
        profile: SpeedProfile,
        gain: f64,
        delay: f64,
        time_constant: f64,
        kp: f64,
        ki: f64,
        friction: f64,
        pulsation: Vec<[f64; 3]>,
    },
}

#[derive(Debug, Clone)]
pub struct Machine {
    pub name: String,
    pub dof: usize,
    pub params: PmsmParams,
    pub drive: MachineDrive,
    pub leakage: f64,
    pub encoder_ppr: u32,
    /// first electrical state in the state vector (fluxes d, q; then controller states)
    pub state: usize,
}

impl Machine {
    #[must_use]
    pub fn n_states(&self) -> usize {
        match self.drive {
            MachineDrive::VectorControl { .. } => 5,
            MachineDrive::Engine { .. } => 3,
            MachineDrive::TorqueSource { .. } => 0,
            MachineDrive::Resistive { .. } => 2,
        }
    }
}

#[derive(Debug, Clone)]
pub struct TorqueInput {
    pub name: String,
    pub dof: usize,
    pub mean: f64,
    pub harmonics: Vec<[f64; 3]>,
}

#[derive(Debug, Clone)]
pub struct DragInput {
    pub name: String,
    pub dof: usize,
    pub model: DragModel,
}
