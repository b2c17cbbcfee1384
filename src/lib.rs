//! sgcloth: woven cloth under environment lighting with spherical Gaussians, on Vulkan compute.
//!
//! The method is specified in `docs/method.md`; the modules follow its sections: [`envmap`],
//! [`gbuffer`] and [`output`] (§7), [`sg`] (§3, §5), [`fabric`] (§2, §6), the data the passes
//! and the references share in [`model`], the f64 CPU references in
//! [`reference`](mod@reference), and the Vulkan passes in [`passes`] over the context in
//! [`gpu`], tied together by [`render`]. The settings and their ranges are in [`config`],
//! read by the scene parser ([`scene`]).
//!
//! Features: `cli` (on by default) adds the tools on top of that core — the command line
//! (`cli`, merged into a `request::RenderRequest`), the benchmarks (`bench`, `accuracy`),
//! the image comparison (`compare`) and the plots (`plot`) — and with them clap, plotters,
//! indicatif and nv-flip. `default-features = false` builds the renderer alone.

#[cfg(feature = "cli")]
pub mod accuracy;
#[cfg(feature = "cli")]
pub mod bench;
pub mod cache;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "cli")]
pub mod compare;
pub mod config;
pub mod envmap;
pub mod error;
mod exrio;
pub mod fabric;
#[cfg(feature = "cli")]
pub mod fit_check;
pub mod frame;
pub mod gbuffer;
pub mod gpu;
pub mod layouts;
pub mod mesh;
pub mod model;
pub mod output;
pub mod passes;
#[cfg(feature = "cli")]
pub mod plot;
pub mod reference;
pub mod render;
#[cfg(feature = "cli")]
pub mod request;
pub mod scene;
pub mod sg;
pub mod sources;
pub mod subset;
#[cfg(test)]
mod testutil;
mod toml_source;

pub use error::{Error, Result};
