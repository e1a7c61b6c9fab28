//! The component library: one file per component type, each implementing [`Assemble`] for its
//! spec (the `type` of [`crate::spec::Component`]), plus [`mesh`], what gear meshes share.
//!
//! Assembly runs in phases over the components in spec order (see
//! [`crate::system::System::build`]): every component's ports ([`Assemble::add_ports`]), then
//! the rigid joints ([`Assemble::add_joints`]), then the elements and inputs between ports
//! ([`Assemble::add_elements`]); once the DOFs and the rigid-body mode are known, the machines
//! ([`Assemble::machine`]). Each phase has a default that adds nothing, so a component
//! implements only the phases it takes part in.
//!
//! Adding a component: a spec struct and a [`crate::spec::Component`] variant, one file here
//! implementing [`Assemble`], and its arm in [`assembler`] (docs/api.md, "Adding a component").

mod coupling;
mod drag;
mod engine;
mod inertia;
pub(crate) mod mesh;
mod planetary;
mod pmsm;
mod rigid;
mod speed_source;
mod spur;
mod torque_source;

use crate::error::ModelError;
use crate::spec::Component;
use crate::system::builder::{Builder, MachineContext};
use crate::system::Machine;

/// How one component type enters the assembled [`crate::system::System`]. `field` is the
/// component's path in the spec (`components[i]`), the prefix of every error it reports.
pub(crate) trait Assemble {
    /// Its `type` in the spec.
    fn type_name(&self) -> &'static str;

    /// Phase 1: the ports (inertias) it owns, its meshes and switches on them, and whether it
    /// defines the nominal rotation.
    fn add_ports(&self, _b: &mut Builder, _field: &str) -> Result<(), ModelError> {
        Ok(())
    }

    /// Phase 2: rigid joints between ports (they merge into one DOF).
    fn add_joints(&self, _b: &mut Builder, _field: &str) -> Result<(), ModelError> {
        Ok(())
    }

    /// Phase 3: elements and inputs between ports other components own.
    fn add_elements(&self, _b: &mut Builder, _field: &str) -> Result<(), ModelError> {
        Ok(())
    }

    /// Phase 4, for a component that called [`Builder::defer_machine`]: its machine, on the DOF
    /// and with the first state index of `ctx`.
    fn machine(&self, _ctx: &MachineContext, _field: &str) -> Result<Option<Machine>, ModelError> {
        Ok(None)
    }
}

/// The assembler of a component.
pub(crate) fn assembler(c: &Component) -> &dyn Assemble {
    match c {
        Component::Inertia(s) => s,
        Component::Pmsm(s) => s,
        Component::Coupling(s) => s,
        Component::Rigid(s) => s,
        Component::Planetary(s) => s,
        Component::Spur(s) => s,
        Component::SpeedSource(s) => s,
        Component::TorqueSource(s) => s,
        Component::Drag(s) => s,
        Component::Engine(s) => s,
    }
}
