//! Every `#[repr(C)]` struct shared with GLSL has the member offsets of its GLSL twin, read
//! from the OpMemberDecorate Offset decorations of the compiled SPIR-V.

use std::collections::HashMap;
use std::mem::offset_of;

use sgcloth::layouts::*;
use sgcloth::passes::spirv;

/// Struct name -> member offsets (by member index), for every struct with a name and offsets.
fn struct_offsets(spv: &[u8]) -> HashMap<String, Vec<Vec<(String, u32)>>> {
    let words: Vec<u32> = spv
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(words[0], 0x0723_0203, "SPIR-V magic");
    let string = |ws: &[u32]| -> String {
        let bytes: Vec<u8> = ws.iter().flat_map(|w| w.to_le_bytes()).collect();
        let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
        String::from_utf8_lossy(&bytes[..end]).into_owned()
    };
    let mut names: HashMap<u32, String> = HashMap::new();
    let mut member_names: HashMap<(u32, u32), String> = HashMap::new();
    let mut offsets: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
    let mut i = 5;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        let opcode = words[i] & 0xffff;
        let ops = &words[i + 1..i + count];
        match opcode {
            5 => {
                names.insert(ops[0], string(&ops[1..]));
            }
            6 => {
                member_names.insert((ops[0], ops[1]), string(&ops[2..]));
            }
            72 if ops[2] == 35 => offsets.entry(ops[0]).or_default().push((ops[1], ops[3])),
            _ => {}
        }
        assert!(count > 0, "malformed SPIR-V");
        i += count;
    }
    let mut out: HashMap<String, Vec<Vec<(String, u32)>>> = HashMap::new();
    for (id, mut members) in offsets {
        let Some(name) = names.get(&id) else { continue };
        members.sort();
        let named = members
            .iter()
            .map(|(m, off)| {
                (
                    member_names.get(&(id, *m)).cloned().unwrap_or_default(),
                    *off,
                )
            })
            .collect();
        out.entry(name.clone()).or_default().push(named);
    }
    out
}

fn check(spv: &[u8], shader: &str, name: &str, expected: &[(&str, usize)]) {
    let all = struct_offsets(spv);
    let variants = all
        .get(name)
        .unwrap_or_else(|| panic!("{shader}: struct {name} not found in SPIR-V"));
    for members in variants {
        let got: Vec<(String, u32)> = members.clone();
        let want: Vec<(String, u32)> = expected
            .iter()
            .map(|(n, o)| (n.to_string(), *o as u32))
            .collect();
        assert_eq!(got, want, "{shader}: layout of {name} (GLSL vs Rust)");
    }
}

macro_rules! layout {
    // The last member is one vec4.
    ($ty:ident { $($field:ident),* }) => {
        layout!($ty { $($field),* } last 16)
    };
    // The last member is `$last` bytes (an array or a nested struct).
    ($ty:ident { $($field:ident),* } last $last:expr) => {
        (
            stringify!($ty),
            vec![$((stringify!($field), offset_of!($ty, $field))),*],
            std::mem::size_of::<$ty>(),
            $last,
        )
    };
}

#[test]
fn shared_structs_match_their_glsl_twins() {
    // The paper's and the full model's shade programs share these (shade_lobe.glsl).
    let shade = vec![
        layout!(GpuLobe {
            axis_sharpness,
            amplitude
        }),
        layout!(GpuGBufferTexel {
            normal_coverage,
            tangent,
            view,
            albedo
        }),
        layout!(ShadeParams {
            albedo_kd,
            fabric,
            table_lambda,
            dims,
            fresnel_low,
            fresnel_high,
            lobe_range
        }),
    ];
    // The full model's fabric buffers, read by shade_full and the reference pass.
    let fabric_buffers = vec![
        layout!(GpuThread { albedo_kd, widths }),
        layout!(GpuFabric {
            fresnel,
            counts,
            fresnel_low,
            fresnel_high,
            threads
        } last std::mem::size_of::<[GpuThread; 2]>()),
        layout!(GpuTangentSample { tilt_weight }),
    ];
    let cases = [
        ("shade", spirv::SHADE, shade.clone()),
        (
            "shade_full",
            spirv::SHADE_FULL,
            [shade.clone(), fabric_buffers.clone()].concat(),
        ),
        (
            "azimuthal_table",
            spirv::AZIMUTHAL_TABLE,
            vec![layout!(TableParams {
                lambda_range,
                sizes
            })],
        ),
        (
            "sg_fit",
            spirv::SG_FIT,
            vec![
                layout!(GpuLobe {
                    axis_sharpness,
                    amplitude
                }),
                layout!(FitTexel {
                    radiance_weight,
                    direction
                }),
                layout!(FitLobeState {
                    p0,
                    p1,
                    m0,
                    m1,
                    v0,
                    v1
                }),
                layout!(FitParams {
                    dims,
                    source,
                    adam,
                    limits,
                    hemisphere
                }),
                layout!(FitLevel { grid, sharpness }),
            ],
        ),
        (
            "gbuffer",
            spirv::GBUFFER,
            vec![
                layout!(GpuGBufferTexel {
                    normal_coverage,
                    tangent,
                    view,
                    albedo
                }),
                layout!(GBufferParams {
                    eye_tan,
                    forward_aspect,
                    right,
                    up,
                    dims,
                    texture
                }),
            ],
        ),
        (
            "background",
            spirv::BACKGROUND,
            vec![
                layout!(GpuGBufferTexel {
                    normal_coverage,
                    tangent,
                    view,
                    albedo
                }),
                layout!(BackgroundParams { dims }),
                layout!(ReferenceAccum { sum, compensation }),
            ],
        ),
        (
            "gbuffer_import",
            spirv::GBUFFER_IMPORT,
            vec![
                layout!(GpuGBufferTexel {
                    normal_coverage,
                    tangent,
                    view,
                    albedo
                }),
                layout!(ImageIoParams { dims }),
            ],
        ),
        (
            "radiance_export",
            spirv::RADIANCE_EXPORT,
            vec![layout!(ImageIoParams { dims })],
        ),
        (
            "composite",
            spirv::COMPOSITE,
            vec![
                layout!(GpuGBufferTexel {
                    normal_coverage,
                    tangent,
                    view,
                    albedo
                }),
                layout!(CompositeParams { dims }),
            ],
        ),
        (
            "raster",
            spirv::RASTER,
            vec![
                layout!(GpuGBufferTexel {
                    normal_coverage,
                    tangent,
                    view,
                    albedo
                }),
                layout!(GBufferParams {
                    eye_tan,
                    forward_aspect,
                    right,
                    up,
                    dims,
                    texture
                }),
                layout!(GpuTriangle { p0, e1, e2 }),
                layout!(GpuTriangleShading {
                    n0,
                    n1,
                    n2,
                    t0,
                    t1,
                    t2
                }),
            ],
        ),
        (
            "reference",
            spirv::REFERENCE,
            vec![
                layout!(FitTexel {
                    radiance_weight,
                    direction
                }),
                layout!(ReferenceParams {
                    albedo_kd,
                    fabric,
                    dims,
                    map
                }),
                layout!(ReferenceAccum { sum, compensation }),
            ]
            .into_iter()
            .chain(fabric_buffers.clone())
            .collect(),
        ),
        (
            "monte_carlo",
            spirv::MONTE_CARLO,
            vec![
                layout!(MonteCarloTexel {
                    direction_keep,
                    weight,
                    alias
                }),
                layout!(MonteCarloParams {
                    albedo_kd,
                    fabric,
                    dims,
                    samples,
                    map
                }),
                layout!(MonteCarloRadiance { radiance_density }),
                layout!(ReferenceAccum { sum, compensation }),
            ],
        ),
    ];
    for (shader, spv, structs) in cases {
        for (name, fields, size, last_size) in structs {
            check(spv, shader, name, &fields);
            // vec4-sized members: the std430 size is the last offset + the last member's size.
            let last = fields.last().map(|f| f.1).unwrap_or(0);
            assert_eq!(
                size,
                last + last_size,
                "{name}: size {size} vs last member at {last} of {last_size} bytes"
            );
        }
    }
}
