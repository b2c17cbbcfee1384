//! The compute passes: one module per pass, each with a GLSL file of the same name.
//!
//! Constants shared with the shaders live here once and reach GLSL as specialization
//! constants, named by one enum per shader beside [`Workgroup`] (ids 0 and 1, the workgroup
//! size of every 2D shader; the 1D fit sets only id 0); a test checks every enum against its
//! shader's SPIR-V.

pub mod azimuthal_table;
pub mod background;
pub mod composite;
pub mod gbuffer;
pub mod gbuffer_import;
pub mod monte_carlo;
pub mod radiance_export;
pub mod raster;
pub mod reference;
pub mod sg_fit;
pub mod shade;
pub mod shade_full;

use crate::error::Result;
use crate::frame::Commands;
use crate::gpu::pipeline::Resource;
use crate::gpu::pipeline::SpecValue;
use crate::gpu::{Context, DescriptorSets, Pipeline, Program, Specialization};
use crate::layouts::ImageIoParams;
use crate::model::bessel::{BESSEL_FAST_COEFFICIENTS, BESSEL_FAST_SHIFT};
use crate::model::fresnel_basis::{self, RANK, SURFACE_DEGREE, VOLUME_DEGREE};

/// SPIR-V of every shader, compiled by build.rs.
pub mod spirv {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// Workgroup of the 2D (per-pixel, per-texel) passes: 8 x 8 = 64 invocations, a multiple of
/// lavapipe's subgroup size 8 and of every desktop GPU's.
pub const WORKGROUP_2D: [u32; 2] = [8, 8];
/// Workgroup of the 1D and reduction kernels (a power of two, <= 1024 for `shared` arrays).
pub const WORKGROUP_1D: u32 = 256;

pub use crate::gpu::MAX_LOOP_ITERATIONS;

crate::spec_constants! {
    /// The workgroup size's specialization constants (`local_size_x_id = 0`,
    /// `local_size_y_id = 1`), shared by every shader (the 1D fit has only x).
    pub enum Workgroup {
        /// Invocations along x.
        X = 0,
        /// Invocations along y (2D passes only).
        Y = 1,
    }
}

/// A range of specialization constants holding one table of numbers: `count` ids from
/// `first`.
macro_rules! spec_range {
    ($(#[$meta:meta])* $name:ident, $first:expr, $count:expr) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub struct $name(u32);

        impl $name {
            /// Every constant, in id order.
            pub const ALL: [$name; $count] = {
                let mut all = [$name(0); $count];
                let mut i = 0;
                while i < $count {
                    all[i] = $name($first + i as u32);
                    i += 1;
                }
                all
            };
        }

        impl crate::gpu::pipeline::SpecId for $name {
            fn id(self) -> u32 {
                self.0
            }
        }
    };
}

spec_range!(
    /// The volume basis's weights (`glsl/include/fresnel_basis.glsl`, in both shade passes):
    /// constant `32 + 4 (j - 2) + k` is the coefficient of `a^j` in `q_k(a)`, j = 2..10
    /// ([`FresnelBasis::weight`](fresnel_basis::FresnelBasis::weight); rows 0 and 1 are
    /// zero).
    VolumeBasisSpec,
    32,
    (VOLUME_DEGREE - 1) * RANK
);

spec_range!(
    /// The surface basis's weights (`glsl/include/fresnel_basis.glsl`): constant
    /// `68 + 4 j + k` is the coefficient of `a^j` in `q_k(a)`, j = 0..5 (row 6 is zero),
    /// and `92 + k` the projection of `c` onto `v_k` (the `F0 c` term).
    SurfaceBasisSpec,
    68,
    (SURFACE_DEGREE + 1) * RANK
);

spec_range!(
    /// The volume basis's Chebyshev coefficients (`glsl/azimuthal_table.comp`): constant
    /// `32 + 11 k + j` is coefficient `j` of function `k`
    /// ([`FresnelBasis::chebyshev`](fresnel_basis::FresnelBasis::chebyshev)).
    TableBasisSpec,
    32,
    (VOLUME_DEGREE + 1) * RANK
);

spec_range!(
    /// The surface basis's Chebyshev coefficients (`glsl/azimuthal_table.comp`): constant
    /// `76 + 7 k + j` is coefficient `j` of function `k`.
    TableSurfaceBasisSpec,
    76,
    (SURFACE_DEGREE + 1) * RANK
);

spec_range!(
    /// The shade passes' `e^{-x} I0(x)` (`glsl/include/cloth.glsl`): constant 96 is the shift
    /// `c`, `97 + j` the coefficient of `t^j`
    /// ([`bessel_i0_scaled_fast`](crate::model::bessel::bessel_i0_scaled_fast)).
    BesselSpec,
    96,
    1 + BESSEL_FAST_COEFFICIENTS.len()
);

crate::spec_constants! {
    /// The shade programs' constants that the f64 twins define (`glsl/include/cloth.glsl`,
    /// `shade_lobe.glsl`, `fresnel_basis.glsl`), set from them ([`shared_constants`]): the
    /// GLSL literals are defaults only, tested equal.
    pub enum SharedSpec {
        /// `MIN_POLE_DISTANCE` ([`crate::reference::sg_closed::MIN_POLE_DISTANCE`]).
        MinPoleDistance = 106,
        /// `MIN_GRADE_SCALE` ([`crate::reference::sg_closed::MIN_GRADE_SCALE`]).
        MinGradeScale = 107,
        /// `WIDE_GAUSSIAN` ([`crate::reference::sg_closed::WIDE_GAUSSIAN`]).
        WideGaussian = 108,
        /// `SHARED_EXTRA_INTERVALS` ([`crate::model::quadrature::SHARED_EXTRA_INTERVALS`]).
        SharedExtraIntervals = 109,
        /// `QUADRATIC_EXTRA_INTERVALS` ([`crate::model::quadrature::QUADRATIC_EXTRA_INTERVALS`]`[0]`).
        QuadraticExtraIntervals = 110,
        /// `QUADRATIC_SHARP_EXTRA_INTERVALS` ([`crate::model::quadrature::QUADRATIC_EXTRA_INTERVALS`]`[1]`).
        QuadraticSharpExtraIntervals = 111,
        /// `SHARP_VOLUME_RATIO` ([`crate::model::quadrature::SHARP_VOLUME_RATIO`]).
        SharpVolumeRatio = 112,
        /// `NEAR_AXIS` ([`crate::reference::sg_closed::NEAR_AXIS`]).
        NearAxis = 113,
        /// `SPOT_POINTS` ([`shade_full::SPOT_POINTS`], the length of [`crate::reference::spot::WEIGHTS`]).
        SpotPoints = 114,
        /// `SPOT_HORIZON` ([`crate::reference::spot::HORIZON`]).
        SpotHorizon = 115,
        /// `VOLUME_BASIS_LAYER` ([`azimuthal_table::VOLUME_BASIS_LAYER`]).
        VolumeBasisLayer = 116,
        /// `SURFACE_BASIS_LAYER` ([`azimuthal_table::SURFACE_BASIS_LAYER`]).
        SurfaceBasisLayer = 117,
    }
}

/// The value of each [`SharedSpec`] constant, from its one definition in Rust.
pub fn shared_constant(c: SharedSpec) -> SpecValue {
    use crate::model::quadrature;
    use crate::reference::{sg_closed, spot};
    match c {
        SharedSpec::MinPoleDistance => SpecValue::F32(sg_closed::MIN_POLE_DISTANCE as f32),
        SharedSpec::MinGradeScale => SpecValue::F32(sg_closed::MIN_GRADE_SCALE as f32),
        SharedSpec::WideGaussian => SpecValue::F32(sg_closed::WIDE_GAUSSIAN as f32),
        SharedSpec::SharedExtraIntervals => {
            SpecValue::Int(i64::from(quadrature::SHARED_EXTRA_INTERVALS))
        }
        SharedSpec::QuadraticExtraIntervals => {
            SpecValue::Int(i64::from(quadrature::QUADRATIC_EXTRA_INTERVALS[0]))
        }
        SharedSpec::QuadraticSharpExtraIntervals => {
            SpecValue::Int(i64::from(quadrature::QUADRATIC_EXTRA_INTERVALS[1]))
        }
        SharedSpec::SharpVolumeRatio => SpecValue::F32(quadrature::SHARP_VOLUME_RATIO as f32),
        SharedSpec::NearAxis => SpecValue::F32(sg_closed::NEAR_AXIS as f32),
        SharedSpec::SpotPoints => SpecValue::Int(shade_full::SPOT_POINTS as i64),
        SharedSpec::SpotHorizon => SpecValue::F32(spot::HORIZON as f32),
        SharedSpec::VolumeBasisLayer => {
            SpecValue::Int(i64::from(azimuthal_table::VOLUME_BASIS_LAYER))
        }
        SharedSpec::SurfaceBasisLayer => {
            SpecValue::Int(i64::from(azimuthal_table::SURFACE_BASIS_LAYER))
        }
    }
}

/// `specialization` with every [`SharedSpec`] constant set ([`shared_constant`]).
pub fn shared_constants(specialization: Specialization) -> Specialization {
    SharedSpec::ALL
        .iter()
        .fold(specialization, |s, &c| s.set(c, shared_constant(c)))
}

/// `specialization` with the constants `ids` set to `values`, in order.
fn set_range<T: crate::gpu::pipeline::SpecId + Copy>(
    specialization: Specialization,
    ids: &[T],
    values: impl Iterator<Item = f64>,
) -> Specialization {
    ids.iter()
        .zip(values)
        .fold(specialization, |s, (&id, value)| s.set(id, value as f32))
}

/// `specialization` with the shade passes' Bessel function set ([`BesselSpec`]).
pub fn bessel_fast(specialization: Specialization) -> Specialization {
    let values = std::iter::once(BESSEL_FAST_SHIFT).chain(BESSEL_FAST_COEFFICIENTS);
    set_range(specialization, &BesselSpec::ALL, values)
}

/// `specialization` with the bases' weights set ([`VolumeBasisSpec`], [`SurfaceBasisSpec`]).
pub fn basis_weights(specialization: Specialization) -> Specialization {
    let volume = fresnel_basis::volume_basis();
    let surface = fresnel_basis::surface_basis();
    // The volume's rows 2..10; the surface's rows 0..5, then <c, w_k>.
    let volume_rows = volume.weight[2..].iter().flatten().copied();
    let surface_rows = surface.weight[..SURFACE_DEGREE]
        .iter()
        .chain(std::iter::once(&surface.projection[1]))
        .flatten()
        .copied();
    let specialization = set_range(specialization, &VolumeBasisSpec::ALL, volume_rows);
    set_range(specialization, &SurfaceBasisSpec::ALL, surface_rows)
}

/// `specialization` with the bases' Chebyshev coefficients set ([`TableBasisSpec`],
/// [`TableSurfaceBasisSpec`]): function by function.
pub fn basis_chebyshev(specialization: Specialization) -> Specialization {
    let volume = fresnel_basis::volume_basis()
        .chebyshev
        .iter()
        .flatten()
        .copied();
    let surface = fresnel_basis::surface_basis()
        .chebyshev
        .iter()
        .flatten()
        .copied();
    let specialization = set_range(specialization, &TableBasisSpec::ALL, volume);
    set_range(specialization, &TableSurfaceBasisSpec::ALL, surface)
}

/// The specialization of a 2D pass's workgroup size to [`WORKGROUP_2D`].
pub fn workgroup_2d() -> Specialization {
    Specialization::new()
        .set(Workgroup::X, WORKGROUP_2D[0])
        .set(Workgroup::Y, WORKGROUP_2D[1])
}

/// The shape of the passes between an embedding application's images and the renderer's
/// buffers ([`gbuffer_import`], [`radiance_export`]): one program over a `width x height`
/// grid, one descriptor set per set of the application's images.
struct ImageIo {
    program: std::sync::Arc<Program>,
    pipeline: Pipeline,
    params: ImageIoParams,
}

impl ImageIo {
    fn new(
        ctx: &std::sync::Arc<Context>,
        name: &str,
        spirv: &[u8],
        width: u32,
        height: u32,
    ) -> Result<Self> {
        let program = Program::new(ctx, name, spirv)?;
        let pipeline = program.pipeline(name, &workgroup_2d())?;
        Ok(ImageIo {
            program,
            pipeline,
            params: ImageIoParams {
                dims: [width, height, 0, 0],
            },
        })
    }

    /// A descriptor set bound to `resources`.
    fn bind(&self, resources: &[(&str, Resource)]) -> Result<DescriptorSets> {
        let sets = self.program.descriptor_sets(self.program.name(), 1)?;
        sets.bind(0, resources)?;
        Ok(sets)
    }

    /// Records the dispatch over the grid through `sets`.
    fn record(&self, c: &Commands<'_>, sets: &DescriptorSets) {
        let [w, h, _, _] = self.params.dims;
        self.pipeline
            .dispatch_threads(c.cmd, sets, 0, [w, h, 1], bytemuck::bytes_of(&self.params));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::pipeline::SpecId;
    use crate::gpu::reflect::{words, Reflection};

    fn ids<T: SpecId>(all: &[T]) -> Vec<u32> {
        all.iter().map(|c| c.id()).collect()
    }

    /// Every shader's specialization constants are exactly its workgroup ids (setting its
    /// local size, in order) and the ids of its Rust enum, and the other way round.
    #[test]
    fn spec_constant_enums_match_the_spirv() {
        use Workgroup::{X, Y};
        // (shader, SPIR-V, the workgroup ids of its local size, its own enum's ids)
        type Shader<'a> = (&'a str, &'a [u8], &'a [Workgroup], Vec<u32>);
        let shaders: [Shader; 12] = [
            (
                "azimuthal_table",
                spirv::AZIMUTHAL_TABLE,
                &[X, Y],
                [
                    ids(azimuthal_table::TableSpec::ALL),
                    ids(&TableBasisSpec::ALL),
                    ids(&TableSurfaceBasisSpec::ALL),
                ]
                .concat(),
            ),
            ("background", spirv::BACKGROUND, &[X, Y], vec![]),
            ("composite", spirv::COMPOSITE, &[X, Y], vec![]),
            ("gbuffer", spirv::GBUFFER, &[X, Y], vec![]),
            ("gbuffer_import", spirv::GBUFFER_IMPORT, &[X, Y], vec![]),
            (
                "monte_carlo",
                spirv::MONTE_CARLO,
                &[X, Y],
                ids(monte_carlo::MonteCarloSpec::ALL),
            ),
            ("radiance_export", spirv::RADIANCE_EXPORT, &[X, Y], vec![]),
            ("raster", spirv::RASTER, &[X, Y], vec![]),
            (
                "reference",
                spirv::REFERENCE,
                &[X, Y],
                ids(reference::ReferenceSpec::ALL),
            ),
            ("sg_fit", spirv::SG_FIT, &[X], ids(sg_fit::FitSpec::ALL)),
            (
                "shade",
                spirv::SHADE,
                &[X, Y],
                [
                    ids(shade::ShadeSpec::ALL),
                    ids(&VolumeBasisSpec::ALL),
                    ids(&SurfaceBasisSpec::ALL),
                    ids(&BesselSpec::ALL),
                    ids(SharedSpec::ALL),
                ]
                .concat(),
            ),
            (
                "shade_full",
                spirv::SHADE_FULL,
                &[X, Y],
                [
                    ids(shade::ShadeSpec::ALL),
                    ids(shade_full::ShadeFullSpec::ALL),
                    ids(&VolumeBasisSpec::ALL),
                    ids(&SurfaceBasisSpec::ALL),
                    ids(&BesselSpec::ALL),
                    ids(SharedSpec::ALL),
                ]
                .concat(),
            ),
        ];
        // Every shader in glsl/ is listed.
        let glsl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("glsl");
        let mut sources: Vec<String> = std::fs::read_dir(glsl)
            .unwrap()
            .filter_map(|e| {
                let name = e.unwrap().file_name().into_string().unwrap();
                name.strip_suffix(".comp").map(str::to_string)
            })
            .collect();
        sources.sort();
        let listed: Vec<&str> = shaders.iter().map(|s| s.0).collect();
        assert_eq!(sources, listed);

        for (name, code, workgroup, own) in shaders {
            let r = Reflection::new(name, &words(name, code).unwrap()).unwrap();
            for (d, dim) in r.local_size.iter().enumerate() {
                let expected = workgroup.get(d).map(|w| w.id());
                assert_eq!(dim.spec_id, expected, "{name}: local size {d}");
            }
            let mut expected = ids(workgroup);
            assert!(
                own.iter().all(|id| !ids(workgroup).contains(id)),
                "{name}: {own:?} reuses a workgroup id"
            );
            expected.extend(&own);
            expected.sort();
            let declared: Vec<u32> = r.spec_constants.iter().map(|c| c.id).collect();
            assert_eq!(declared, expected, "{name}: SpecIds vs the Rust enums");
        }
    }

    /// Each constant the shade programs share with the twins is set from Rust, and the GLSL
    /// literal it replaces (the default) is that value too, so that the two cannot drift.
    #[test]
    fn shared_constants_are_the_rust_values() {
        let set = shared_constants(Specialization::default());
        for (name, code) in [("shade", spirv::SHADE), ("shade_full", spirv::SHADE_FULL)] {
            let r = Reflection::new(name, &words(name, code).unwrap()).unwrap();
            for &c in SharedSpec::ALL {
                let id = crate::gpu::pipeline::SpecId::id(c);
                let declared = r
                    .spec_constant(id)
                    .unwrap_or_else(|| panic!("{name}: {c:?}"));
                let bits = match shared_constant(c) {
                    SpecValue::F32(v) => v.to_bits(),
                    SpecValue::Int(v) => v as u32,
                    SpecValue::Bool(b) => u32::from(b),
                };
                assert_eq!(declared.default, bits, "{name}: {c:?}'s GLSL literal");
                assert!(set.value(id) == Some(shared_constant(c)), "{c:?} not set");
            }
        }
        assert_eq!(
            shade_full::SPOT_POINTS as usize,
            crate::reference::spot::WEIGHTS.len()
        );
    }
}
