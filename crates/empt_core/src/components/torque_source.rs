//! An external torque on a port: a mean plus harmonics of the port's nominal angle.

use super::Assemble;
use crate::error::{check_range, ModelError};
use crate::spec::TorqueSourceSpec;
use crate::system::builder::Builder;

impl Assemble for TorqueSourceSpec {
    fn type_name(&self) -> &'static str {
        "torque_source"
    }

    fn add_elements(&self, b: &mut Builder, f: &str) -> Result<(), ModelError> {
        let s = self;
        let n = b.port(&format!("{f}.port"), &s.port)?;
        check_range(&format!("{f}.mean"), s.mean, -1e9, 1e9)?;
        for (i, h) in s.harmonics.iter().enumerate() {
            check_range(&format!("{f}.harmonics[{i}][0]"), h[0], -1e4, 1e4)?;
            check_range(&format!("{f}.harmonics[{i}][1]"), h[1], -1e9, 1e9)?;
            check_range(&format!("{f}.harmonics[{i}][2]"), h[2], -1e6, 1e6)?;
        }
        b.torque(s.name.clone(), n, s.mean, s.harmonics.clone());
        Ok(())
    }
}
