//! Lat-long environment maps (METHOD.md §7): conventions, loading and sanitising.
//!
//! Texel `(i, j)`, column `i`, row `j` from the top: `u = (i + 0.5) / W`, `v = (j + 0.5) / H`,
//! `phi = 2 pi u`, `theta = pi v` (polar angle from +Y),
//! `d = (sin theta cos phi, cos theta, sin theta sin phi)`.

use std::f64::consts::PI;
use std::path::PathBuf;

/// What sanitising found in a map's texels (counted per texel, not per channel).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SanitizeReport {
    /// Texels with a NaN channel.
    pub nan: usize,
    /// Texels with an infinite channel.
    pub inf: usize,
    /// Texels with a negative (finite) channel, set to 0.
    pub negative: usize,
    /// Most negative value seen.
    pub most_negative: f32,
}

/// A linear-radiance lat-long map, `width = 2 height`, rows from the top (+Y).
#[derive(Clone, Debug)]
pub struct EnvMap {
    /// Columns `W`.
    pub width: u32,
    /// Rows `H`.
    pub height: u32,
    /// Row-major RGB radiance, finite and >= 0.
    pub texels: Vec<[f32; 3]>,
    /// The file it came from (for messages); empty for generated maps.
    pub source: PathBuf,
    /// What sanitising changed.
    pub report: SanitizeReport,
}

impl EnvMap {
    /// Direction of the centre of texel `(i, j)`.
    pub fn direction(width: u32, height: u32, i: u32, j: u32) -> [f64; 3] {
        let phi = 2.0 * PI * (i as f64 + 0.5) / width as f64;
        let theta = PI * (j as f64 + 0.5) / height as f64;
        [
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        ]
    }

    /// Solid angle of a texel in row `j`: `(2 pi / W)(pi / H) sin(theta)`.
    pub fn solid_angle(width: u32, height: u32, j: u32) -> f64 {
        let theta = PI * (j as f64 + 0.5) / height as f64;
        (2.0 * PI / width as f64) * (PI / height as f64) * theta.sin()
    }

    /// Continuous texel coordinates `(u, v)` in [0, 1) x [0, 1] of a unit direction.
    pub fn uv_of(d: [f64; 3]) -> (f64, f64) {
        let theta = d[1].clamp(-1.0, 1.0).acos();
        let mut phi = d[2].atan2(d[0]);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        (phi / (2.0 * PI), theta / PI)
    }

    /// A constant map (white furnace and tests).
    pub fn constant(width: u32, height: u32, rgb: [f32; 3]) -> Self {
        EnvMap {
            width,
            height,
            texels: vec![rgb; (width * height) as usize],
            source: PathBuf::new(),
            report: SanitizeReport::default(),
        }
    }

    /// Texel `(i, j)`.
    pub fn texel(&self, i: u32, j: u32) -> [f32; 3] {
        self.texels[(j * self.width + i) as usize]
    }
}
