//! sgcloth: woven cloth under environment lighting with spherical Gaussians, on Vulkan compute.
//!
//! # Using the library
//!
//! A render is a [`render::SceneSettings`] (the objects' G-buffers and fabrics, where the
//! lobes come from, the shading's settings) rendered on a [`gpu::Context`] under an
//! [`envmap::EnvMap`]. [`render::render`] does it once; a [`render::Renderer`] keeps the
//! passes for further frames (a fabric edit or new lobes re-run only the shade pass, see
//! [`render::Renderer::set_lobes`] for a turntable). An application with its own Vulkan
//! device records the shading into its own command buffers instead: [`embed`].
//!
//! ```
//! use sgcloth::config::{Camera, LobeSource, ShadeConfig, Shape};
//! use sgcloth::envmap::EnvMap;
//! use sgcloth::fabric::Fabric;
//! use sgcloth::gpu::{Context, ContextOptions};
//! use sgcloth::passes::gbuffer::GBufferInput;
//! use sgcloth::render::{render, SceneSettings};
//! use sgcloth::sg::Lobe;
//!
//! # fn main() -> sgcloth::Result<()> {
//! let ctx = Context::new(&ContextOptions { validation: true, ..Default::default() })?;
//! // A sky of one broad lobe, given rather than fitted to a map.
//! let sky = vec![Lobe { axis: [0.0, 1.0, 0.0], sharpness: 2.0, amplitude: [1.0; 3], source: false }];
//! let settings = SceneSettings::single(
//!     16,
//!     16,
//!     GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
//!     Fabric::preset("satin-charmeuse")?,
//!     LobeSource::Given(sky),
//!     ShadeConfig::default(),
//! );
//! let out = render(&ctx, &EnvMap::constant(8, 4, [0.0; 3]), &settings)?;
//! // Linear RGB radiance and coverage per pixel, row 0 at the top.
//! let lit = out.rgba.iter().filter(|p| p[3] > 0.0 && p[1] > 0.0).count();
//! assert!(lit > 50, "{lit} lit pixels");
//! assert!(ctx.validation_log().messages().is_empty());
//! # Ok(())
//! # }
//! ```
//!
//! The method is specified in `docs/method.md`; the modules follow its sections: [`envmap`],
//! [`gbuffer`] and [`output`] (§7), [`sg`] (§3, §5), [`fabric`] (§2, §6), the data the passes
//! and the references share in [`model`], the f64 CPU references in
//! [`reference`](mod@reference), and the Vulkan passes in [`passes`] over the context in
//! [`gpu`], tied together by [`render`]. The settings and their ranges are in [`config`],
//! read by the scene parser ([`scene`]). Nothing here reads environment variables, prints or
//! writes files unless asked: the lobe cache ([`cache`]) is used when a
//! [`config::LobeSource::Cached`] names its directory.
//!
//! Features: `cli` (on by default) adds the tools on top of that core — the command line
//! (`cli`, merged into a `request::RenderRequest`), the benchmarks (`bench`, `accuracy`),
//! the image comparison (`compare`) and the plots (`plot`) — and with them clap, plotters,
//! indicatif and nv-flip. `default-features = false` builds the renderer alone:
//!
//! ```toml
//! sgcloth = { path = "../sgcloth", default-features = false }
//! ```

#![warn(missing_docs)]

#[cfg(feature = "cli")]
pub mod accuracy;
pub mod animation;
#[cfg(feature = "cli")]
pub mod bench;
pub mod cache;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "cli")]
pub mod compare;
pub mod config;
pub mod embed;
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
pub mod texture;
mod toml_source;

pub use error::{Error, Result};

/// The README's Rust snippet, compiled with the doctests so that it stays true to the API.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
