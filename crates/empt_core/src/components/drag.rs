//! A speed-dependent drag torque on a port (the models of [`crate::drag`]).

use super::Assemble;
use crate::error::ModelError;
use crate::spec::DragSpec;
use crate::system::builder::Builder;

impl Assemble for DragSpec {
    fn type_name(&self) -> &'static str {
        "drag"
    }

    fn add_elements(&self, b: &mut Builder, f: &str) -> Result<(), ModelError> {
        let n = b.port(&format!("{f}.port"), &self.port)?;
        self.model.validate(&format!("{f}.model"))?;
        b.drag(self.name.clone(), n, self.model.clone());
        Ok(())
    }
}
