//! A fixed random subset of an image's covered pixels. The accuracy sweep takes its errors
//! there (docs/method.md §2.1): the reference still integrates every texel of the full map,
//! but only for these pixels, so sweeps at the sizes users render (256², 512²) stay
//! affordable; the SG and Monte Carlo frames are rendered whole and compared on the same
//! pixels.

use crate::layouts::GpuGBufferTexel;
use crate::passes::gbuffer::GBufferInput;
use crate::render::SceneSettings;

/// Pixels the sweep takes its errors on, by default.
pub const DEFAULT_ERROR_PIXELS: usize = 2048;

/// Whether a G-buffer texel is shaded (as the shade and reference passes decide: coverage
/// above 0, a non-zero finite tangent and view).
pub fn is_covered(t: &GpuGBufferTexel) -> bool {
    let nonzero = |v: &[f32]| v.iter().all(|x| x.is_finite()) && v.iter().any(|&x| x != 0.0);
    t.normal_coverage[3] > 0.0 && nonzero(&t.tangent[..3]) && nonzero(&t.view[..3])
}

/// `count` distinct covered pixels of `texels` (all of them when fewer are covered), drawn
/// uniformly by a partial Fisher–Yates shuffle seeded with `seed`, in increasing order.
pub fn covered_subset(texels: &[GpuGBufferTexel], count: usize, seed: u64) -> Vec<usize> {
    let mut covered: Vec<usize> = (0..texels.len())
        .filter(|&i| is_covered(&texels[i]))
        .collect();
    let n = count.min(covered.len());
    let mut state = seed;
    for k in 0..n {
        let r = splitmix64(&mut state);
        // Uniform in k..len (the bias of a 64-bit modulo is below 2^-40 here).
        let j = k + (r % (covered.len() - k) as u64) as usize;
        covered.swap(k, j);
    }
    covered.truncate(n);
    covered.sort_unstable();
    covered
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The pixels `indices` of `image`.
pub fn pick<T: Copy>(image: &[T], indices: &[usize]) -> Vec<T> {
    indices.iter().map(|&i| image[i]).collect()
}

/// Widest row of [`subset_settings`]' image.
pub const SUBSET_ROW: usize = 4096;

/// `settings` (of one object) reduced to the pixels `indices` of `texels`: an image of those
/// G-buffer texels in rows of at most [`SUBSET_ROW`], the last padded with background
/// texels, for the reference passes. Its first `indices.len()` pixels are the subset's, in
/// order.
pub fn subset_settings(
    settings: &SceneSettings,
    texels: &[GpuGBufferTexel],
    indices: &[usize],
) -> SceneSettings {
    let n = indices.len().max(1);
    let width = n.min(SUBSET_ROW);
    let height = n.div_ceil(width);
    let mut picked = pick(texels, indices);
    picked.resize(width * height, GpuGBufferTexel::default());
    let mut out = SceneSettings {
        width: width as u32,
        height: height as u32,
        ..settings.clone()
    };
    out.objects.truncate(1);
    for o in &mut out.objects {
        o.gbuffer = GBufferInput::Texels(picked.clone());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texel(covered: bool) -> GpuGBufferTexel {
        GpuGBufferTexel {
            normal_coverage: [0.0, 0.0, 1.0, if covered { 1.0 } else { 0.0 }],
            tangent: [1.0, 0.0, 0.0, 0.0],
            view: [0.0, 0.0, 1.0, 0.0],
            albedo: [0.0; 4],
        }
    }

    #[test]
    fn subset_is_fixed_distinct_sorted_and_covered() {
        let texels: Vec<GpuGBufferTexel> = (0..5000).map(|i| texel(i % 3 != 0)).collect();
        let a = covered_subset(&texels, 700, 7);
        assert_eq!(a, covered_subset(&texels, 700, 7));
        assert_ne!(a, covered_subset(&texels, 700, 8));
        assert_eq!(a.len(), 700);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert!(a.iter().all(|&i| is_covered(&texels[i])));
        // Spread over the image, not a prefix: both halves are drawn from.
        let low = a.iter().filter(|&&i| i < 2500).count();
        assert!((250..450).contains(&low), "{low} of 700 in the first half");
        // Fewer covered pixels than asked: all of them.
        let all = covered_subset(&texels[..30], 100, 1);
        assert_eq!(all.len(), 20);
    }

    #[test]
    fn degenerate_texels_are_not_covered() {
        let mut t = texel(true);
        assert!(is_covered(&t));
        t.tangent = [0.0; 4];
        assert!(!is_covered(&t));
        let mut t = texel(true);
        t.view = [f32::NAN, 0.0, 1.0, 0.0];
        assert!(!is_covered(&t));
    }
}
