//! The assembled model's types under their former path: everything of [`crate::system`] is
//! re-exported here, so `empt_core::model::System` and the other `model::X` paths keep working.

pub use crate::system::*;
