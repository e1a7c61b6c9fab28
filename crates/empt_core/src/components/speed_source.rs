//! A speed source: a kinematically driven port (not a state) turning at its profile plus a
//! fluctuation of one order; it always defines the nominal rotation.

use super::Assemble;
use crate::error::{check_positive, check_range, ModelError};
use crate::profile::SpeedProfile;
use crate::spec::SpeedSourceSpec;
use crate::system::builder::Builder;
use crate::system::Prescribed;

impl Assemble for SpeedSourceSpec {
    fn type_name(&self) -> &'static str {
        "speed_source"
    }

    fn add_ports(&self, b: &mut Builder, f: &str) -> Result<(), ModelError> {
        let s = self;
        let n = b.node(s.name.clone(), 0.0);
        check_range(&format!("{f}.fluctuation"), s.fluctuation, -1e4, 1e4)?;
        check_positive(&format!("{f}.fluctuation_order"), s.fluctuation_order)?;
        b.prescribe(n, Prescribed { amplitude: s.fluctuation, order: s.fluctuation_order });
        let p = SpeedProfile::from_spec(&s.speed, &format!("{f}.speed"))?;
        // a speed source always defines the nominal rotation
        b.set_reference(n, p);
        Ok(())
    }
}
