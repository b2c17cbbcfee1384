//! The frame recorder (`sgcloth::frame`): every pass recorded is timed under its name, in
//! order, whatever the number of passes (the query pools grow), names recorded more than once
//! in a frame get their occurrence, and a recipe of several passes runs in one submission.

use crate::common;

use sgcloth::config::TableConfig;
use sgcloth::frame::{submit, Pass};
use sgcloth::gpu::timestamps::PASSES_PER_POOL;
use sgcloth::gpu::Timestamps;
use sgcloth::passes::azimuthal_table::AzimuthalTable;

#[test]
fn query_pools_grow_with_the_passes_of_a_frame() {
    let config = TableConfig {
        lambda_samples: 8,
        u_samples: 4,
        ..TableConfig::default()
    };
    common::with_gpu(|ctx| {
        let table = AzimuthalTable::new(ctx, config, 1).expect("table");
        let mut timestamps = Timestamps::new(ctx);
        // More passes than two pools hold.
        let n = 2 * PASSES_PER_POOL + 3;
        let times = submit(ctx, &mut timestamps, |rec| {
            for _ in 0..n {
                rec.record(&table)?;
            }
            Ok(())
        })
        .expect("frame");
        assert_eq!(timestamps.pool_count(), 3);
        let names: Vec<String> = times.pass_ms.iter().map(|p| p.0.clone()).collect();
        let want: Vec<String> = (0..n)
            .map(|k| format!("{}[{k}]", AzimuthalTable::NAME))
            .collect();
        assert_eq!(names, want);
        assert!(
            times.pass_ms.iter().all(|p| p.1.is_finite() && p.1 >= 0.0),
            "{:?}",
            times.pass_ms
        );
        // A later frame of one pass reuses the pools: its name stands alone.
        let times = submit(ctx, &mut timestamps, |rec| rec.record(&table)).expect("frame");
        assert_eq!(timestamps.pool_count(), 3);
        assert_eq!(times.pass_ms.len(), 1);
        assert_eq!(times.pass_ms[0].0, AzimuthalTable::NAME);
        // An empty frame times nothing.
        let times = submit(ctx, &mut timestamps, |_| Ok(())).expect("empty frame");
        assert!(times.pass_ms.is_empty());
    });
}
