//! Compact bright sources of an environment map (a sun, lamps) taken out of the fit and
//! shaded as spot lights (docs/method.md §5.1).
//!
//! The fit sees the map through a broad prefilter on a coarse grid, so a fitted sun is
//! broader than the real one; with masking each point sees only its upper hemisphere and
//! that broad lobe leaks across the horizon of points that face away from it. The rule:
//! a texel whose luminance exceeds `ratio` times the map's mean luminance (solid-angle
//! weighted) is a source texel; its light above that threshold `T` (its RGB scaled by `1 -
//! T / Y`) is taken out, the rest stays in the map the lobes are fitted to. Source texels
//! that touch (8 neighbours, columns wrap) form one source; the brightest `max` sources by
//! their energy are kept, the light of the others stays in the map. Each source is stored
//! as a lobe `mu exp(lambda (w . xi - 1))`: `xi` the centroid of its excess luminance,
//! `lambda = 2 / E[theta^2]` from the spread of that luminance about `xi` (each texel
//! counting its own extent, so one texel gives the lobe of a texel's size), and `mu` such
//! that the lobe's energy is the source's excess, per channel; marked [`Lobe::source`] where
//! its spot ([`spot_radius`]) is at most [`MAX_SPOT_RADIUS_DEG`], so that the shade passes
//! light it by a quadrature of the lobe's own profile (`crate::reference::spot`).

use crate::envmap::{luminance, EnvMap};
use crate::error::{Error, Result};
use crate::sg::{sg_mass, Lobe, MAX_SHARPNESS};

/// The rule that decides what is a source ([`extract`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceRule {
    /// A texel brighter than this many times the map's mean luminance is a source texel
    /// (> 1, finite).
    pub ratio: f64,
    /// Most sources kept (1..=[`MAX_SOURCES`]).
    pub max: usize,
}

/// Most sources a map gives.
pub const MAX_SOURCES: usize = 8;

/// The largest radius of a source shaded as a spot light ([`spot_radius`]): a wider one
/// stays a lobe.
pub const MAX_SPOT_RADIUS_DEG: f64 = 5.0;

/// The radius of the spot light of a source lobe of sharpness `lambda`: two deviations of
/// its profile, `2 sigma = 2 / sqrt(lambda)` (`E[theta^2] = 2 sigma^2 = 2 / lambda`), where
/// the shade passes' rule takes its outer points.
pub fn spot_radius(lambda: f64) -> f64 {
    2.0 / lambda.max(f64::MIN_POSITIVE).sqrt()
}

/// The rule where none is asked for: the default one where some fabric has masking (where a
/// fitted sun would leak across the horizons, docs/method.md §5.1), none otherwise (the
/// paper's all-SG fit).
pub fn auto_rule(fabrics: &[crate::fabric::Fabric]) -> Option<SourceRule> {
    fabrics.iter().any(|f| f.masking).then(SourceRule::default)
}

/// The fit's hemispheres' term where none is asked for ([`crate::config::FitConfig::hemisphere`]):
/// [`DEFAULT_HEMISPHERE_WEIGHT`] where some fabric has masking (its points see their
/// normal's hemisphere only, docs/method.md §5), 0 otherwise (the paper's L2 fit).
pub fn auto_hemisphere(fabrics: &[crate::fabric::Fabric]) -> f32 {
    if fabrics.iter().any(|f| f.masking) {
        DEFAULT_HEMISPHERE_WEIGHT
    } else {
        0.0
    }
}

/// The weight of the fit's hemispheres' term for masked fabrics.
pub const DEFAULT_HEMISPHERE_WEIGHT: f32 = 0.1;

/// The default threshold over the map's mean luminance.
pub const DEFAULT_SOURCE_RATIO: f64 = 100.0;

impl Default for SourceRule {
    fn default() -> Self {
        SourceRule {
            ratio: DEFAULT_SOURCE_RATIO,
            max: MAX_SOURCES,
        }
    }
}

impl SourceRule {
    /// Checks the ratio and the count, naming the one outside its range.
    pub fn validate(&self) -> Result<()> {
        if !(self.ratio.is_finite() && self.ratio > 1.0) {
            return Err(Error::param(
                "sources",
                crate::error::show_number(self.ratio),
                "the source threshold must be a finite multiple > 1 of the map's mean luminance",
            ));
        }
        if !(1..=MAX_SOURCES).contains(&self.max) {
            return Err(Error::param(
                "max sources",
                self.max,
                format!("must lie in 1..={MAX_SOURCES}"),
            ));
        }
        Ok(())
    }
}

/// A map's sources ([`extract`]).
#[derive(Clone, Debug)]
pub struct Sources {
    /// The map without the sources' excess light: what the lobes are fitted to.
    pub residual: EnvMap,
    /// One lobe per source, brightest first (the compact ones marked [`Lobe::source`]).
    pub lobes: Vec<Lobe>,
    /// The share of the map's luminance integral the sources carry, in [0, 1].
    pub share: f64,
}

/// The sources of `env` by `rule` (module docs); none (the map unchanged) where no texel
/// passes the threshold.
pub fn extract(env: &EnvMap, rule: SourceRule) -> Sources {
    let (w, h) = (env.width as usize, env.height as usize);
    let omega: Vec<f64> = (0..h)
        .map(|j| EnvMap::solid_angle(env.width, env.height, j as u32))
        .collect();
    let total = env.luminance_integral();
    let mean = total / omega.iter().sum::<f64>().max(f64::MIN_POSITIVE) / w as f64;
    let threshold = rule.ratio * mean;
    let none = || Sources {
        residual: env.clone(),
        lobes: Vec::new(),
        share: 0.0,
    };
    if !(threshold > 0.0 && threshold.is_finite()) {
        return none();
    }
    let hot: Vec<bool> = env
        .texels
        .iter()
        .map(|t| luminance(*t) > threshold)
        .collect();
    // Connected components of the source texels (8 neighbours, columns wrap).
    let mut label = vec![usize::MAX; w * h];
    let mut components: Vec<Vec<usize>> = Vec::new();
    for start in 0..w * h {
        if !hot[start] || label[start] != usize::MAX {
            continue;
        }
        let id = components.len();
        let mut members = vec![start];
        label[start] = id;
        let mut next = 0;
        while next < members.len() {
            let k = members[next];
            next += 1;
            let (i, j) = (k % w, k / w);
            for dj in [-1i64, 0, 1] {
                let jj = j as i64 + dj;
                if jj < 0 || jj >= h as i64 {
                    continue;
                }
                for di in [-1i64, 0, 1] {
                    let ii = (i as i64 + di).rem_euclid(w as i64) as usize;
                    let n = jj as usize * w + ii;
                    if hot[n] && label[n] == usize::MAX {
                        label[n] = id;
                        members.push(n);
                    }
                }
            }
        }
        components.push(members);
    }
    // Each component's excess energy (luminance) for the ranking.
    let excess = |k: usize| -> [f64; 3] {
        let t = env.texels[k];
        let y = luminance(t);
        let keep = threshold / y;
        t.map(|c| c as f64 * (1.0 - keep))
    };
    let lum3 = |c: [f64; 3]| -> f64 {
        crate::envmap::LUMINANCE_709[0] * c[0]
            + crate::envmap::LUMINANCE_709[1] * c[1]
            + crate::envmap::LUMINANCE_709[2] * c[2]
    };
    let mut ranked: Vec<(f64, usize)> = components
        .iter()
        .enumerate()
        .map(|(id, members)| {
            let e: f64 = members
                .iter()
                .map(|&k| lum3(excess(k)) * omega[k / w])
                .sum();
            (e, id)
        })
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    ranked.truncate(rule.max);
    if ranked.is_empty() {
        return none();
    }
    let mut residual = env.clone();
    let mut lobes = Vec::new();
    let mut taken = 0.0;
    let (half_theta, half_phi) = (
        0.5 * std::f64::consts::PI / h as f64,
        std::f64::consts::PI / w as f64,
    );
    for (energy, id) in ranked {
        let members = &components[id];
        let mut rgb = [0.0f64; 3];
        let mut centroid = [0.0f64; 3];
        for &k in members {
            let e = excess(k);
            let o = omega[k / w];
            let d = EnvMap::direction(env.width, env.height, (k % w) as u32, (k / w) as u32);
            let y = lum3(e) * o;
            for c in 0..3 {
                rgb[c] += e[c] * o;
                centroid[c] += y * d[c];
            }
        }
        let len = (centroid[0].powi(2) + centroid[1].powi(2) + centroid[2].powi(2)).sqrt();
        if !(len > 0.0 && energy > 0.0) {
            continue;
        }
        let axis = centroid.map(|c| c / len);
        // E[theta^2] about the axis: each texel's offset plus its own extent (a cell of
        // sides 2a x 2b has a second moment (a^2 + b^2) / 3 about its centre).
        let mut spread = 0.0;
        for &k in members {
            let o = omega[k / w];
            let d = EnvMap::direction(env.width, env.height, (k % w) as u32, (k / w) as u32);
            let cos = (d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2]).clamp(-1.0, 1.0);
            let sin_theta = d[0].hypot(d[2]);
            let (a, b) = (sin_theta * half_phi, half_theta);
            let own = (a * a + b * b) / 3.0;
            spread += lum3(excess(k)) * o * (cos.acos().powi(2) + own);
        }
        spread /= energy;
        let lambda = (2.0 / spread).clamp(1.0, MAX_SHARPNESS);
        let mass = 2.0 * std::f64::consts::PI * sg_mass(lambda);
        lobes.push(Lobe {
            axis,
            sharpness: lambda,
            amplitude: rgb.map(|e| e / mass),
            source: spot_radius(lambda) <= MAX_SPOT_RADIUS_DEG.to_radians(),
        });
        for &k in members {
            let e = excess(k);
            let t = &mut residual.texels[k];
            for c in 0..3 {
                t[c] = (t[c] as f64 - e[c]).max(0.0) as f32;
            }
        }
        taken += energy;
    }
    Sources {
        residual,
        lobes,
        share: if total > 0.0 { taken / total } else { 0.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` map of `sky` with `hot` added at the given texels.
    fn map(w: u32, h: u32, sky: f32, hot: &[((u32, u32), [f32; 3])]) -> EnvMap {
        let mut texels = vec![[sky; 3]; (w * h) as usize];
        for &((i, j), v) in hot {
            let t = &mut texels[(j * w + i) as usize];
            for c in 0..3 {
                t[c] += v[c];
            }
        }
        EnvMap {
            width: w,
            height: h,
            texels,
            source: Default::default(),
            report: Default::default(),
        }
    }

    fn energy(lobe: &Lobe) -> f64 {
        let e = lobe.energy();
        crate::envmap::LUMINANCE_709
            .iter()
            .zip(e)
            .map(|(k, e)| k * e)
            .sum()
    }

    #[test]
    fn a_sun_is_taken_out_with_its_energy() {
        // A 3x2-texel sun of 5000 on a sky of 1, 256 x 128.
        let sun: Vec<((u32, u32), [f32; 3])> =
            [(40, 30), (41, 30), (42, 30), (40, 31), (41, 31), (42, 31)]
                .iter()
                .map(|&p| (p, [5000.0, 4000.0, 3000.0]))
                .collect();
        let env = map(256, 128, 1.0, &sun);
        let s = extract(&env, SourceRule::default());
        assert_eq!(s.lobes.len(), 1);
        let lobe = s.lobes[0];
        assert!(lobe.source, "a sun of 3 x 2 texels is a spot light");
        // Energy kept: the residual plus the lobe is the map.
        let kept = s.residual.luminance_integral() + energy(&lobe);
        let total = env.luminance_integral();
        assert!((kept - total).abs() < 1e-9 * total, "{kept} vs {total}");
        // The sun holds about as much light as the sky (6 texels of 5000 x 0.28 msr).
        assert!(s.share > 0.4 && s.share < 0.5, "share {}", s.share);
        // The axis between the sun's texels, the residual at the threshold there.
        let centre = EnvMap::direction(256, 128, 41, 30);
        let below = EnvMap::direction(256, 128, 41, 31);
        let mid: Vec<f64> = (0..3).map(|c| 0.5 * (centre[c] + below[c])).collect();
        let len = mid.iter().map(|x| x * x).sum::<f64>().sqrt();
        let cos: f64 = (0..3).map(|c| lobe.axis[c] * mid[c] / len).sum();
        assert!(
            cos.acos() < 0.2f64.to_radians(),
            "axis off by {} rad",
            cos.acos()
        );
        let mean = total / (4.0 * std::f64::consts::PI);
        let y = luminance(s.residual.texel(41, 30));
        assert!(
            (y - 100.0 * mean).abs() < 1e-3 * y,
            "{y} vs {}",
            100.0 * mean
        );
        // The sky is untouched; the lobe is about the sun's size (3 x 2 texels of 1.4 deg).
        assert_eq!(s.residual.texel(100, 100), [1.0; 3]);
        let width = (2.0 / lobe.sharpness).sqrt().to_degrees();
        assert!(width > 0.8 && width < 2.0, "lobe width {width} deg");
        // Colour: the excess is the texels' own colour, scaled.
        assert!(lobe.amplitude[0] > lobe.amplitude[1] && lobe.amplitude[1] > lobe.amplitude[2]);
    }

    #[test]
    fn no_source_in_an_even_map_and_the_brightest_kept() {
        let even = map(64, 32, 2.0, &[]);
        let s = extract(&even, SourceRule::default());
        assert!(s.lobes.is_empty() && s.share == 0.0);
        assert_eq!(s.residual.texels, even.texels);
        let black = map(64, 32, 0.0, &[]);
        assert!(extract(&black, SourceRule::default()).lobes.is_empty());
        // Two suns, one kept: the brighter; the other stays in the map.
        let two = map(64, 32, 1.0, &[((10, 10), [1e5; 3]), ((40, 12), [3e5; 3])]);
        let one = extract(
            &two,
            SourceRule {
                max: 1,
                ..SourceRule::default()
            },
        );
        assert_eq!(one.lobes.len(), 1);
        let bright = EnvMap::direction(64, 32, 40, 12);
        let cos: f64 = (0..3).map(|c| one.lobes[0].axis[c] * bright[c]).sum();
        assert!(cos > 0.9999, "{cos}");
        assert_eq!(one.residual.texel(10, 10), two.texel(10, 10));
        assert_eq!(extract(&two, SourceRule::default()).lobes.len(), 2);
    }

    #[test]
    fn a_source_across_the_seam_is_one() {
        let env = map(64, 32, 1.0, &[((0, 16), [1e5; 3]), ((63, 16), [1e5; 3])]);
        let s = extract(&env, SourceRule::default());
        assert_eq!(s.lobes.len(), 1);
        // Its axis on the seam (phi = 0: +x).
        assert!(
            s.lobes[0].axis[0] > 0.99 && s.lobes[0].axis[2].abs() < 1e-9,
            "{:?}",
            s.lobes[0].axis
        );
    }

    #[test]
    fn sources_and_the_hemispheres_term_are_on_by_default_where_a_fabric_masks() {
        let paper = crate::fabric::Fabric::preset("satin-charmeuse").expect("preset");
        let full = crate::fabric::Fabric::preset("sadeghi-velvet").expect("preset");
        assert_eq!(auto_rule(std::slice::from_ref(&paper)), None);
        assert_eq!(auto_hemisphere(std::slice::from_ref(&paper)), 0.0);
        assert_eq!(
            auto_hemisphere(&[paper.clone(), full.clone()]),
            DEFAULT_HEMISPHERE_WEIGHT
        );
        assert_eq!(auto_rule(&[paper, full]), Some(SourceRule::default()));
        // A sun of a few texels is a spot light; a source wider than the limit stays a lobe.
        assert!(spot_radius(2e4) < MAX_SPOT_RADIUS_DEG.to_radians());
        assert!(spot_radius(100.0) > MAX_SPOT_RADIUS_DEG.to_radians());
    }

    #[test]
    fn bad_rules_are_named() {
        for (rule, name) in [
            (SourceRule { ratio: 1.0, max: 8 }, "sources"),
            (
                SourceRule {
                    ratio: f64::NAN,
                    max: 8,
                },
                "sources",
            ),
            (
                SourceRule {
                    ratio: 50.0,
                    max: 0,
                },
                "max sources",
            ),
            (
                SourceRule {
                    ratio: 50.0,
                    max: 9,
                },
                "max sources",
            ),
        ] {
            let e = rule.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
        SourceRule::default().validate().unwrap();
    }
}
