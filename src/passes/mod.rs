//! The compute passes: one module per pass, each with a GLSL file of the same name.
//!
//! Constants shared with the shaders live here once and reach GLSL as specialization
//! constants (ids 0 and 1 are always the workgroup size).

pub mod azimuthal_table;
pub mod composite;
pub mod gbuffer;
pub mod monte_carlo;
pub mod raster;
pub mod reference;
pub mod sg_fit;
pub mod shade;

/// SPIR-V of every shader, compiled by build.rs.
pub mod spirv {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// Workgroup of the 2D (per-pixel, per-texel) passes: 8 x 8 = 64 invocations, a multiple of
/// lavapipe's subgroup size 8 and of every desktop GPU's.
pub const WORKGROUP_2D: [u32; 2] = [8, 8];
/// Workgroup of the 1D and reduction kernels (a power of two, <= 1024 for `shared` arrays).
pub const WORKGROUP_1D: u32 = 256;

/// Most loop iterations one shader invocation may run, all loops together. Lavapipe's LLVM
/// backend counts the back-edges of every loop of an invocation in one counter that is never
/// reset, and ends every loop once it reaches 65535 (`LP_MAX_TGSI_LOOP_ITERATIONS`): a
/// longer loop silently stops early. Passes size their work per dispatch to stay within
/// half of that (the reference pass's texel chunks, Monte Carlo's sample chunks, the fit's
/// NNLS sweeps and grid).
pub const MAX_LOOP_ITERATIONS: u32 = 32768;

/// Workgroups needed to cover `n` items with groups of `size`.
pub fn groups(n: u32, size: u32) -> u32 {
    n.div_ceil(size)
}

/// Specialization constants for the workgroup size.
pub fn workgroup_2d_constants() -> [(u32, u32); 2] {
    [(0, WORKGROUP_2D[0]), (1, WORKGROUP_2D[1])]
}
