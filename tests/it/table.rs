//! The azimuthal table filled on the GPU against the f64 quadrature of N_p, at several
//! table sizes, including the range edges (lambda_min, lambda_max, u = 0, u = pi), and the
//! Fresnel bases' moments against the same powers in f64.

use crate::common;

use sgcloth::config::TableConfig;
use sgcloth::frame::submit;
use sgcloth::gpu::Timestamps;
use sgcloth::model::fresnel_basis::{surface_basis, volume_basis};
use sgcloth::passes::azimuthal_table::{AzimuthalTable, TABLE_MAX_POWER};
use sgcloth::reference::azimuthal::n_p;

#[test]
fn table_texels_match_f64_quadrature() {
    for (w, h) in [(128, 64), (32, 16)] {
        let config = TableConfig {
            lambda_samples: w,
            u_samples: h,
            ..TableConfig::default()
        };
        let values = common::with_gpu(|ctx| {
            let table = AzimuthalTable::new(ctx, config, TABLE_MAX_POWER).expect("table");
            let times =
                submit(ctx, &mut Timestamps::new(ctx), |rec| rec.record(&table)).expect("submit");
            let ms = times.pass_ms[0].1;
            println!("table {w}x{h}: {ms:.3} ms on {}", ctx.describe());
            (
                table.read().expect("read"),
                table.read_volume_basis().expect("read"),
                table.read_surface_basis().expect("read"),
            )
        });
        let (values, volume_moments, surface_moments) = values;
        let mut worst = (0.0f64, 0u32, 0u32, 0u32);
        for p in 1..=TABLE_MAX_POWER {
            for i in 0..h {
                for k in 0..w {
                    let want = n_p(p, config.lambda_at(k), config.u_at(i));
                    let got = values[p as usize - 1][i as usize][k as usize] as f64;
                    assert!(got.is_finite() && (0.0..=1.0 + 1e-6).contains(&got));
                    let err = (got - want).abs();
                    if err > worst.0 {
                        worst = (err, p, k, i);
                    }
                }
            }
        }
        let (err, p, k, i) = worst;
        println!(
            "{w}x{h}: worst |N_p GPU - f64| = {err:.2e} at p={p}, lambda={:.4e}, u={:.4}",
            config.lambda_at(k),
            config.u_at(i)
        );
        // f32 Simpson with 256 panels per piece: measured worst ~1e-6 on lavapipe.
        assert!(err < 2e-5, "table error {err:.3e} at p={p} k={k} i={i}");

        // The basis layers: M_k = E[v_k(c)], in f64 from the exact powers.
        for (name, moments) in [("volume", &volume_moments), ("surface", &surface_moments)] {
            let mut worst = (0.0f64, 0usize, 0u32, 0u32);
            for i in 0..h {
                for k in 0..w {
                    let n: [f64; 10] = std::array::from_fn(|p| {
                        n_p(p as u32 + 1, config.lambda_at(k), config.u_at(i))
                    });
                    let want = if name == "volume" {
                        volume_basis().moments(&n)
                    } else {
                        surface_basis().moments(&n)
                    };
                    for (j, want) in want.iter().enumerate() {
                        let got = moments[j][i as usize][k as usize] as f64;
                        assert!(got.is_finite(), "{name} M_{j} at k={k} i={i}: {got}");
                        let err = (got - want).abs();
                        if err > worst.0 {
                            worst = (err, j, k, i);
                        }
                    }
                }
            }
            let (err, j, k, i) = worst;
            println!(
                "{w}x{h}: worst |M_k GPU - f64| of the {name} basis = {err:.2e} at k={j}, \
                 lambda={:.4e}, u={:.4}",
                config.lambda_at(k),
                config.u_at(i)
            );
            // The functions are of order 1 (mean square 1 on the Chebyshev nodes), evaluated
            // by Clenshaw's recurrence in fp32 at each Simpson node. Measured 1.4e-5 (volume),
            // at the texel of the powers' own worst error (9.3e-6): the quadrature's, not the
            // basis's.
            assert!(
                err < 3e-5,
                "{name} basis moment error {err:.3e} at k={j} k={k} i={i}"
            );
        }
    }
}
