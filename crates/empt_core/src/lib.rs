//! # empt_core
//!
//! Dynamics of electro-mechanical power-trains (electric machines, couplings, gearboxes) and
//! gearbox fault detection from stator current. Pure Rust; the Python binding lives in `empt_py`.
//!
//! - [`spec`]: the serialisable component description of a power-train;
//! - [`model`]: assembly of a component graph into a [`model::System`] (DOFs, elements, switches);
//! - [`integrate`]: event-aware integrators (generalized-alpha implicit, Dormand-Prince explicit);
//! - [`modal`]: modes, two-mass reduction and transfer functions;
//! - [`signal`]: the resonance-residual fault-detection pipeline;
//! - [`freq`]: characteristic fault frequencies; [`rattle`]: gear-rattle analysis.

pub mod drag;
pub mod dynamics;
pub mod error;
pub mod freq;
pub mod integrate;
pub mod modal;
pub mod model;
pub mod pmsm;
pub mod profile;
pub mod rattle;
pub mod settle;
pub mod signal;
pub mod spec;
pub mod sweep;

pub use error::{EmptError, Result};
