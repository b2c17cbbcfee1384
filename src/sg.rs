//! Spherical Gaussian lobes (docs/method.md §3) and their JSON file format (§7).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::layouts::GpuLobe;

/// Largest lobe count the fit and shade passes accept.
pub const MAX_LOBES: usize = 64;

/// Size of a lobe buffer the shade passes read, whatever the lobe count: they read the
/// lobes as a uniform block of `MAX_LOBES` lobes (docs/method.md §3.8), so a buffer bound
/// there holds that many, the unused ones zero.
pub const LOBE_BUFFER_BYTES: u64 = (MAX_LOBES * std::mem::size_of::<GpuLobe>()) as u64;

/// Largest lobe sharpness accepted (a lobe of 1e8 is 0.006 degrees wide; beyond, fp32
/// products of sharpness and angles lose meaning).
pub const MAX_SHARPNESS: f64 = 1e8;
/// Largest lobe amplitude accepted (sums of lobes stay finite in fp32).
pub const MAX_AMPLITUDE: f64 = 1e30;

/// One lobe `G(w) = mu exp(lambda (w . xi - 1))`, world space.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lobe {
    /// Unit axis `xi`.
    pub axis: [f64; 3],
    /// Sharpness `lambda` (> 0).
    pub sharpness: f64,
    /// RGB amplitude `mu` (>= 0).
    pub amplitude: [f64; 3],
    /// A compact bright source of the map ([`crate::sources`]), shaded as a spot light: a
    /// quadrature of the model under the lobe's own profile, with its horizon cut, not the
    /// closed form (docs/method.md §5.1).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub source: bool,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LobeFile {
    lobes: Vec<Lobe>,
}

impl Lobe {
    /// Radiance of the lobe in direction `w` (unit). Uses `|w - xi|^2 / 2` for `1 - w.xi`,
    /// which does not cancel for nearby directions.
    pub fn eval(&self, w: [f64; 3]) -> [f64; 3] {
        let d2: f64 = (0..3).map(|k| (w[k] - self.axis[k]).powi(2)).sum();
        let g = (-self.sharpness * 0.5 * d2).exp();
        self.amplitude.map(|m| m * g)
    }

    /// Integral of the lobe over the sphere, per channel: `2 pi mu m(lambda)`.
    pub fn energy(&self) -> [f64; 3] {
        let m = sg_mass(self.sharpness);
        self.amplitude.map(|a| 2.0 * std::f64::consts::PI * a * m)
    }

    /// Whether the lobe carries light (the fit leaves the lobes it does not need at 0).
    pub fn is_used(&self) -> bool {
        self.amplitude.iter().any(|&a| a > 0.0)
    }

    /// The lobe of the map rotated about +Y by `rotation_deg`, as a scene's
    /// `[environment] rotation` rotates the map (right-handed: a feature at azimuth `phi`,
    /// direction `(sin theta cos phi, cos theta, sin theta sin phi)`, moves to
    /// `phi - rotation`). A map's fit rotated so is the fit of the rotated map, without
    /// fitting again: the same sum of lobes with turned axes.
    pub fn rotated_about_y(&self, rotation_deg: f64) -> Lobe {
        let (s, c) = rotation_deg.to_radians().sin_cos();
        let [x, y, z] = self.axis;
        Lobe {
            axis: [x * c + z * s, y, z * c - x * s],
            ..*self
        }
    }
}

/// `(1 - e^{-2x}) / x`: the integral of `exp(x (w.xi - 1))` over the sphere over 2 pi.
pub fn sg_mass(x: f64) -> f64 {
    -(-2.0 * x).exp_m1() / x
}

/// Checks a lobe count against `1..=MAX_LOBES`.
pub fn validate_lobe_count(n: usize) -> Result<()> {
    if n == 0 || n > MAX_LOBES {
        return Err(Error::param(
            "lobes",
            n,
            format!("lobe count must lie in 1..={MAX_LOBES}"),
        ));
    }
    Ok(())
}

/// Checks every lobe's values; `origin` names where they came from.
pub fn validate_lobes(lobes: &[Lobe], origin: &Path) -> Result<()> {
    if lobes.is_empty() || lobes.len() > MAX_LOBES {
        return Err(Error::file(
            origin,
            format!("{} lobes; expected 1..={MAX_LOBES}", lobes.len()),
        ));
    }
    for (i, l) in lobes.iter().enumerate() {
        let len = l.axis.iter().map(|a| a * a).sum::<f64>().sqrt();
        if !l.axis.iter().all(|a| a.is_finite()) || (len - 1.0).abs() > 1e-3 {
            return Err(Error::file(
                origin,
                format!("lobe {i}: axis {:?} is not a unit vector", l.axis),
            ));
        }
        if !(l.sharpness > 0.0 && l.sharpness <= MAX_SHARPNESS) {
            return Err(Error::file(
                origin,
                format!(
                    "lobe {i}: sharpness {} must lie in (0, {MAX_SHARPNESS:e}]",
                    l.sharpness
                ),
            ));
        }
        if !l
            .amplitude
            .iter()
            .all(|a| (0.0..=MAX_AMPLITUDE).contains(a))
        {
            return Err(Error::file(
                origin,
                format!(
                    "lobe {i}: amplitude {:?} must lie in [0, {MAX_AMPLITUDE:e}]",
                    l.amplitude
                ),
            ));
        }
    }
    Ok(())
}

/// Reads lobes from the JSON of docs/method.md §7; renormalises axes within 1e-3 of unit length.
pub fn load_lobes(path: &Path) -> Result<Vec<Lobe>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    // serde reads a struct from an array too (`[[...]]` as `{"lobes": [...]}`): only the
    // documented object is a lobe file.
    if !text.trim_start().starts_with('{') {
        return Err(Error::file(
            path,
            "not a lobe file: expected a JSON object {\"lobes\": [...]} (docs/method.md §7)",
        ));
    }
    let file: LobeFile = serde_json::from_str(&text)
        .map_err(|e| Error::file(path, format!("not a lobe file: {e}")))?;
    validate_lobes(&file.lobes, path)?;
    Ok(file
        .lobes
        .into_iter()
        .map(|mut l| {
            let len = l.axis.iter().map(|a| a * a).sum::<f64>().sqrt();
            l.axis = l.axis.map(|a| a / len);
            l
        })
        .collect())
}

/// Writes lobes as JSON; the file appears only when complete.
pub fn save_lobes(path: &Path, lobes: &[Lobe]) -> Result<()> {
    let text = serde_json::to_string_pretty(&LobeFile {
        lobes: lobes.to_vec(),
    })
    .map_err(|e| Error::file(path, format!("cannot encode lobes: {e}")))?;
    crate::output::write_atomically(path, text.as_bytes())
}

/// Converts lobes to their GPU form: the lobes that carry light ([`Lobe::is_used`]) first,
/// each marked used (`amplitude.w` = [`GPU_LOBE`]; the sources, [`GPU_SPOT`], after the
/// others), then one unused lobe (`amplitude.w = 0`) where
/// some were dropped or none is left. The shade pass stops at the first unused lobe, as it
/// does after a fit's matching pursuit (docs/method.md §3): dark lobes cost nothing.
pub fn gpu_lobes(lobes: &[Lobe]) -> Vec<GpuLobe> {
    // The sources (spot lights) after the lobes, each in its order.
    let used: Vec<&Lobe> = lobes
        .iter()
        .filter(|l| l.is_used() && !l.source)
        .chain(lobes.iter().filter(|l| l.is_used() && l.source))
        .collect();
    let mut out: Vec<GpuLobe> = used
        .iter()
        .map(|l| gpu_lobe(l, if l.source { GPU_SPOT } else { GPU_LOBE }))
        .collect();
    if out.len() < lobes.len() || out.is_empty() {
        let dark = Lobe {
            axis: [0.0, 1.0, 0.0],
            sharpness: 1.0,
            amplitude: [0.0; 3],
            source: false,
        };
        out.push(gpu_lobe(&dark, 0.0));
    }
    out
}

/// `GpuLobe::amplitude[3]` of a lobe shaded as a lobe.
pub const GPU_LOBE: f32 = 1.0;
/// `GpuLobe::amplitude[3]` of a source shaded as a spot light ([`Lobe::source`]; the shade
/// passes test `amplitude.w > 1.5`).
pub const GPU_SPOT: f32 = 2.0;

/// [`gpu_lobes`] padded with zero lobes to `MAX_LOBES`: the contents of a lobe buffer the
/// shade passes read ([`LOBE_BUFFER_BYTES`]).
pub fn gpu_lobe_block(lobes: &[Lobe]) -> Vec<GpuLobe> {
    let mut block = gpu_lobes(lobes);
    block.resize(block.len().max(MAX_LOBES), GpuLobe::default());
    block
}

fn gpu_lobe(l: &Lobe, used: f32) -> GpuLobe {
    GpuLobe {
        axis_sharpness: [
            l.axis[0] as f32,
            l.axis[1] as f32,
            l.axis[2] as f32,
            l.sharpness as f32,
        ],
        amplitude: [
            l.amplitude[0] as f32,
            l.amplitude[1] as f32,
            l.amplitude[2] as f32,
            used,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotated_lobe_follows_the_maps_rotation() {
        // Rotating the map by k texel widths moves texel i's direction to texel i - k's.
        let (w, h) = (64, 32);
        for (k, j) in [(5u32, 7u32), (13, 20), (60, 2)] {
            let rotation = 360.0 * k as f64 / w as f64;
            for i in [0u32, 9, 40] {
                let lobe = Lobe {
                    axis: crate::envmap::EnvMap::direction(w, h, i, j),
                    sharpness: 30.0,
                    amplitude: [1.0, 2.0, 3.0],
                    source: false,
                };
                let moved = crate::envmap::EnvMap::direction(w, h, (i + w - k) % w, j);
                let r = lobe.rotated_about_y(rotation);
                for c in 0..3 {
                    assert!((r.axis[c] - moved[c]).abs() < 1e-12, "{r:?} vs {moved:?}");
                }
                assert_eq!((r.sharpness, r.amplitude), (lobe.sharpness, lobe.amplitude));
                // A full turn is the identity; rotations compose.
                let back = r.rotated_about_y(-rotation);
                let turn = lobe.rotated_about_y(360.0);
                for c in 0..3 {
                    assert!((back.axis[c] - lobe.axis[c]).abs() < 1e-12);
                    assert!((turn.axis[c] - lobe.axis[c]).abs() < 1e-12);
                }
            }
        }
    }

    fn lobe(amplitude: f64) -> Lobe {
        Lobe {
            axis: [0.0, 0.0, 1.0],
            sharpness: 5.0,
            amplitude: [amplitude, 0.5 * amplitude, 0.0],
            source: false,
        }
    }

    #[test]
    fn gpu_lobes_put_used_lobes_first_and_mark_the_end() {
        let all_used = gpu_lobes(&[lobe(1.0), lobe(2.0)]);
        assert_eq!(all_used.len(), 2);
        assert!(all_used.iter().all(|l| l.amplitude[3] == 1.0));
        let mixed = gpu_lobes(&[lobe(0.0), lobe(1.0), lobe(0.0), lobe(3.0)]);
        let amplitudes: Vec<[f32; 4]> = mixed.iter().map(|l| l.amplitude).collect();
        assert_eq!(
            amplitudes,
            vec![
                [1.0, 0.5, 0.0, 1.0],
                [3.0, 1.5, 0.0, 1.0],
                [0.0, 0.0, 0.0, 0.0]
            ]
        );
        // A dark set still uploads one (unused) lobe: buffers cannot be empty.
        let dark = gpu_lobes(&[lobe(0.0)]);
        assert_eq!(dark.len(), 1);
        assert_eq!(dark[0].amplitude, [0.0; 4]);
    }

    #[test]
    fn the_lobe_block_fills_the_shade_passes_uniform_block() {
        let lobes = [lobe(1.0), lobe(0.0), lobe(2.0)];
        let block = gpu_lobe_block(&lobes);
        assert_eq!(
            (block.len() * std::mem::size_of::<GpuLobe>()) as u64,
            LOBE_BUFFER_BYTES
        );
        assert_eq!(block[..3], gpu_lobes(&lobes)[..]);
        assert!(block[3..].iter().all(|l| *l == GpuLobe::default()));
        let full = vec![lobe(1.0); MAX_LOBES];
        assert_eq!(gpu_lobe_block(&full).len(), MAX_LOBES);
    }

    #[test]
    fn json_round_trip() {
        let dir = std::env::temp_dir().join(format!("sgcloth-sg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lobes.json");
        let lobes = vec![
            Lobe {
                axis: [0.0, 1.0, 0.0],
                sharpness: 3.5,
                amplitude: [1.0, 2.0, 3.0],
                source: false,
            },
            Lobe {
                axis: [0.6, 0.0, 0.8],
                sharpness: 1200.0,
                amplitude: [1e4, 9e3, 8e3],
                source: false,
            },
        ];
        save_lobes(&path, &lobes).unwrap();
        assert_eq!(load_lobes(&path).unwrap(), lobes);
        std::fs::write(
            &path,
            r#"{"lobes": [{"axis": [0,0,2], "sharpness": 1, "amplitude": [1,1,1]}]}"#,
        )
        .unwrap();
        let e = load_lobes(&path).unwrap_err().to_string();
        assert!(e.contains("lobes.json") && e.contains("unit"), "{e}");
        // Strict: unknown fields of the file and of a lobe, and any other top level.
        for (text, needle) in [
            (
                r#"{"lobes": [{"axis": [0,1,0], "sharpness": 1, "amplitude": [1,1,1]}], "x": 1}"#,
                "unknown field `x`",
            ),
            (
                r#"{"lobes": [{"axis": [0,1,0], "sharpness": 1, "amplitude": [1,1,1], "w": 2}]}"#,
                "unknown field `w`",
            ),
            ("[]", "expected a JSON object"),
            (
                r#"[[{"axis": [0,1,0], "sharpness": 1, "amplitude": [1,1,1]}]]"#,
                "JSON object",
            ),
            ("", "JSON object"),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = load_lobes(&path).unwrap_err().to_string();
            assert!(
                e.contains("lobes.json") && e.contains(needle),
                "{text}: {e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn lobe_counts() {
        assert!(validate_lobe_count(0).is_err());
        assert!(validate_lobe_count(65).is_err());
        assert!(validate_lobe_count(1).is_ok() && validate_lobe_count(64).is_ok());
    }
}
