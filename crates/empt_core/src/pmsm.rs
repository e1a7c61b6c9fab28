//! pmsm
