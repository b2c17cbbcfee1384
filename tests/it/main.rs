//! The integration tests: one module per capability, in one test crate so that the library
//! and its dependencies are linked once. GPU tests run on a validated context each
//! (`common::with_gpu`), whose own validation log they check, so they may run in parallel.

mod common;

mod docs;

mod bench;
mod bench_accuracy;
mod cli;
mod convergence;
mod effects;
mod embed;
mod fit;
mod frame;
mod fresnel;
mod full_model;
mod golden;
mod gpu_context;
mod layouts;
mod loop_limits;
mod memory;
mod mesh;
mod monte_carlo;
mod parsers;
mod reference_pass;
mod render;
mod request;
mod scene_objects;
mod sg_full;
mod shade;
mod spots;
mod stability;
mod table;
mod textures;
mod validation_catch;
