//! Resonance-residual fault detection (Fig 5.13, 5.18). Owned by the fault-detection work.
