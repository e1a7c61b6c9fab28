//! A rigid joint: its two ports become one DOF (merged before any element is placed).

use super::Assemble;
use crate::error::ModelError;
use crate::spec::RigidSpec;
use crate::system::builder::Builder;

impl Assemble for RigidSpec {
    fn type_name(&self) -> &'static str {
        "rigid"
    }

    fn add_joints(&self, b: &mut Builder, f: &str) -> Result<(), ModelError> {
        let a = b.port(&format!("{f}.between[0]"), &self.between[0])?;
        let c = b.port(&format!("{f}.between[1]"), &self.between[1])?;
        b.join(a, c);
        Ok(())
    }
}
