//! f64 CPU references of the model and of the SG integrals.
