//! Plots of a run (placeholder until written).
