//! f64 twin of the SG fit's prefilter (docs/method.md §5; kernels DOWNSAMPLE and BLUR of
//! `glsl/sg_fit.comp`): the map box-averaged into the fit grid with each texel's light placed
//! at its luminance-weighted centroid, convolved with a normalised von Mises–Fisher kernel of
//! sharpness kappa and sampled at the grid's texel centres; and the lobes as seen through
//! the same kernel. The sum runs over every texel (the GPU skips rows where the kernel is
//! below e^-18 of its peak).

use crate::envmap::{EnvMap, LUMINANCE_709};
use crate::sg::{sg_mass, Lobe};

/// One texel of the prefiltered grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridTexel {
    /// Centre direction.
    pub direction: [f64; 3],
    /// Solid angle.
    pub solid_angle: f64,
    /// Prefiltered radiance at the centre.
    pub radiance: [f64; 3],
}

/// The prefiltered map on the fit grid.
#[derive(Clone, Debug, PartialEq)]
pub struct PrefilteredGrid {
    /// Grid width.
    pub width: u32,
    /// Grid height.
    pub height: u32,
    /// Prefilter sharpness.
    pub kappa: f64,
    /// Row-major texels, row 0 at the top.
    pub texels: Vec<GridTexel>,
}

/// Sharpness of a lobe of sharpness `lambda` seen through the prefilter.
pub fn blurred_sharpness(lambda: f64, kappa: f64) -> f64 {
    lambda * kappa / (lambda + kappa)
}

/// The lobe `l` seen through the prefilter at `w`: the SG of the blurred sharpness with the
/// lobe's integral.
pub fn blurred_lobe(l: &Lobe, kappa: f64, w: [f64; 3]) -> [f64; 3] {
    let lb = blurred_sharpness(l.sharpness, kappa);
    let scale = sg_mass(l.sharpness) / sg_mass(lb);
    let d2: f64 = (0..3).map(|k| (w[k] - l.axis[k]).powi(2)).sum();
    let shape = scale * (-0.5 * lb * d2).exp();
    l.amplitude.map(|a| a * shape)
}

impl PrefilteredGrid {
    /// Prefilters `env`, whose width must be a multiple of `width` (and its height of
    /// `width / 2`), as the GPU fit's source is.
    pub fn new(env: &EnvMap, width: u32, kappa: f64) -> Self {
        let height = (width / 2).max(1);
        let block = env.width / width;
        assert!(
            block >= 1 && env.width == block * width && env.height == block * height,
            "{}x{} does not box-average to {width}x{height}",
            env.width,
            env.height
        );
        // Energy and centroid of every grid texel.
        let mut points = Vec::with_capacity((width * height) as usize);
        let mut texels = Vec::with_capacity((width * height) as usize);
        for j in 0..height {
            for i in 0..width {
                let (mut energy, mut centroid, mut weight) = ([0.0; 3], [0.0; 3], 0.0);
                for b in 0..block {
                    let row = j * block + b;
                    let omega = EnvMap::solid_angle(env.width, env.height, row);
                    for a in 0..block {
                        let c = env.texel(i * block + a, row).map(|x| x as f64);
                        let lum: f64 = (0..3).map(|k| LUMINANCE_709[k] * c[k]).sum();
                        let d = EnvMap::direction(env.width, env.height, i * block + a, row);
                        for k in 0..3 {
                            energy[k] += omega * c[k];
                            centroid[k] += omega * lum * d[k];
                        }
                        weight += omega;
                    }
                }
                let centre = EnvMap::direction(width, height, i, j);
                let len = centroid.iter().map(|x| x * x).sum::<f64>().sqrt();
                let point = if len > 0.0 {
                    centroid.map(|x| x / len)
                } else {
                    centre
                };
                points.push((energy, point));
                texels.push(GridTexel {
                    direction: centre,
                    solid_angle: weight,
                    radiance: [0.0; 3],
                });
            }
        }
        let norm = 1.0 / (2.0 * std::f64::consts::PI * sg_mass(kappa));
        for t in &mut texels {
            let mut sum = [0.0; 3];
            for (energy, point) in &points {
                let d2: f64 = (0..3).map(|k| (t.direction[k] - point[k]).powi(2)).sum();
                let g = (-0.5 * kappa * d2).exp();
                for k in 0..3 {
                    sum[k] += energy[k] * g;
                }
            }
            t.radiance = sum.map(|x| norm * x);
        }
        PrefilteredGrid {
            width,
            height,
            kappa,
            texels,
        }
    }

    /// Relative L2 error (solid-angle weighted) of `lobes`, seen through the prefilter,
    /// against the prefiltered map.
    pub fn relative_error(&self, lobes: &[Lobe]) -> f64 {
        let (mut err, mut norm) = (0.0, 0.0);
        for t in &self.texels {
            let mut model = [0.0; 3];
            for l in lobes {
                let v = blurred_lobe(l, self.kappa, t.direction);
                for k in 0..3 {
                    model[k] += v[k];
                }
            }
            for (m, r) in model.iter().zip(&t.radiance) {
                err += t.solid_angle * (m - r).powi(2);
                norm += t.solid_angle * r.powi(2);
            }
        }
        (err / norm.max(1e-300)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant map stays constant away from the poles; the two rows at each pole carry
    /// the lat-long midpoint rule's O(h^2) error (its integrand sin(theta) g has a slope at
    /// theta = 0), 1.6% at the default 64 x 32 grid and kappa = 50, below 1e-3 from four rows
    /// (22 degrees) from the pole.
    #[test]
    fn a_constant_map_stays_constant_away_from_the_poles() {
        const POLE_ROWS: u32 = 4;
        let env = EnvMap::constant(1024, 512, [1.0; 3]);
        let g = PrefilteredGrid::new(&env, 64, 50.0);
        let mut worst_pole: f64 = 0.0;
        let mut rows = Vec::new();
        for j in 0..g.height {
            let mut worst: f64 = 0.0;
            for i in 0..g.width {
                let e = (g.texels[(j * g.width + i) as usize].radiance[0] - 1.0).abs();
                worst = worst.max(e);
            }
            rows.push(worst);
            if j < POLE_ROWS || j >= g.height - POLE_ROWS {
                worst_pole = worst_pole.max(worst);
            } else {
                assert!(worst < 1e-3, "row {j}: {worst}");
            }
        }
        println!("constant map prefiltered: worst error per row {rows:?}");
        assert!(worst_pole < 0.02, "{worst_pole}");
    }

    /// A point light is prefiltered exactly: the vMF around it, with its energy.
    #[test]
    fn a_point_light_becomes_the_vmf() {
        let mut env = EnvMap::constant(256, 128, [0.0; 3]);
        env.texels[(3 * 256 + 17) as usize] = [1e4; 3];
        let energy = 1e4 * EnvMap::solid_angle(256, 128, 3);
        let dir = EnvMap::direction(256, 128, 17, 3);
        let g = PrefilteredGrid::new(&env, 64, 50.0);
        for t in &g.texels {
            let d2: f64 = (0..3).map(|k| (t.direction[k] - dir[k]).powi(2)).sum();
            let want = energy * (-25.0 * d2).exp() / (2.0 * std::f64::consts::PI * sg_mass(50.0));
            assert!((t.radiance[0] - want).abs() <= 1e-9 * want.max(1e-300) + 1e-300);
        }
    }
}
