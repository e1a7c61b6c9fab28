//! Monte Carlo fault sweeps (parallel, reproducible).
