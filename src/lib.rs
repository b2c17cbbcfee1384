//! sgcloth: woven cloth under environment lighting with spherical Gaussians, on Vulkan compute.
//!
//! The method is specified in `docs/method.md`; the modules follow its sections: [`envmap`],
//! [`gbuffer`] and [`output`] (§7), [`sg`] (§3, §5), [`fabric`] (§2), the f64 CPU references
//! in [`reference`](mod@reference), and the Vulkan passes in [`passes`] over the context in [`gpu`], tied
//! together by [`render`]. The settings and their ranges are in [`config`], read by the
//! scene parser ([`scene`]) and the command line ([`cli`], merged into a
//! [`request::RenderRequest`]); the benchmarks are in [`mod@bench`] and [`accuracy`], the image
//! comparison in [`compare`].

pub mod accuracy;
pub mod bench;
pub mod cache;
pub mod cli;
pub mod compare;
pub mod config;
pub mod envmap;
pub mod error;
mod exrio;
pub mod fabric;
pub mod fit_check;
pub mod frame;
pub mod gbuffer;
pub mod gpu;
pub mod layouts;
pub mod mesh;
pub mod output;
pub mod passes;
pub mod plot;
pub mod reference;
pub mod render;
pub mod request;
pub mod scene;
pub mod sg;
pub mod sources;
pub mod subset;
#[cfg(test)]
mod testutil;
mod toml_source;

pub use error::{Error, Result};
