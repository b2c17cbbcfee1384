//! GPU timestamps around passes, in query pools that grow with the passes recorded.

use std::sync::Arc;

use ash::vk;

use super::Context;
use crate::error::Result;

/// Passes one query pool holds (two queries each); a frame that records more gets another
/// pool.
pub const PASSES_PER_POOL: u32 = 16;

/// Begin/end timestamp pairs, one per named pass of a submission. Pools are added while
/// recording when the passes outgrow them, so a frame may record any number of passes.
pub struct Timestamps {
    ctx: Arc<Context>,
    pools: Vec<vk::QueryPool>,
    names: Vec<String>,
}

impl Timestamps {
    /// An empty set; the first pool is created by the first [`Timestamps::begin`].
    pub fn new(ctx: &Arc<Context>) -> Self {
        Timestamps {
            ctx: ctx.clone(),
            pools: Vec::new(),
            names: Vec::new(),
        }
    }

    /// Query pools created so far (for tests of the growth).
    pub fn pool_count(&self) -> usize {
        self.pools.len()
    }

    /// Records the reset of every pool; call once at the start of the command buffer.
    pub fn reset(&mut self, cmd: vk::CommandBuffer) {
        self.names.clear();
        for &pool in &self.pools {
            // SAFETY: cmd is recording; the pool is not in use by pending work (every
            // submission is waited for before the next is recorded).
            unsafe {
                self.ctx
                    .device
                    .cmd_reset_query_pool(cmd, pool, 0, PASSES_PER_POOL * 2)
            };
        }
    }

    /// The pool and first query of pass `k`.
    fn slot(&self, k: usize) -> (vk::QueryPool, u32) {
        let per = PASSES_PER_POOL as usize;
        (self.pools[k / per], (k % per) as u32 * 2)
    }

    /// Records the start of pass `name`, adding a pool (reset in `cmd`) when the others are
    /// full.
    pub fn begin(&mut self, cmd: vk::CommandBuffer, name: &str) -> Result<()> {
        let k = self.names.len();
        if k == self.pools.len() * PASSES_PER_POOL as usize {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(PASSES_PER_POOL * 2);
            // SAFETY: valid device.
            let pool = unsafe { self.ctx.device.create_query_pool(&info, None) }?;
            self.ctx.name(pool, "pass timestamps");
            self.pools.push(pool);
            // SAFETY: cmd is recording; the new pool is unused.
            unsafe {
                self.ctx
                    .device
                    .cmd_reset_query_pool(cmd, pool, 0, PASSES_PER_POOL * 2)
            };
        }
        self.names.push(name.to_string());
        let (pool, q) = self.slot(k);
        // SAFETY: cmd is recording; the query was reset.
        unsafe {
            self.ctx
                .device
                .cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, pool, q)
        };
        Ok(())
    }

    /// Records the end of the pass begun last.
    pub fn end(&mut self, cmd: vk::CommandBuffer) {
        let (pool, q) = self.slot(self.names.len() - 1);
        // SAFETY: cmd is recording; the query was reset.
        unsafe {
            self.ctx.device.cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                pool,
                q + 1,
            )
        };
    }

    /// The pass durations in milliseconds, after the submission completed, in the order
    /// recorded. A name recorded more than once in the submission gets its occurrence as a
    /// suffix (`shade[0]`, `shade[1]`, ...); a name recorded once stays as it is.
    pub fn read(&self) -> Result<Vec<(String, f64)>> {
        let period = self.ctx.properties.limits.timestamp_period as f64;
        let mut out = Vec::with_capacity(self.names.len());
        for (p, names) in self.names.chunks(PASSES_PER_POOL as usize).enumerate() {
            let mut raw = vec![0u64; names.len() * 2];
            // SAFETY: the submission that wrote these queries has completed.
            unsafe {
                self.ctx.device.get_query_pool_results(
                    self.pools[p],
                    0,
                    &mut raw,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            }?;
            for (i, name) in names.iter().enumerate() {
                let ticks = raw[2 * i + 1].saturating_sub(raw[2 * i]);
                out.push((name.clone(), ticks as f64 * period * 1e-6));
            }
        }
        let mut seen = std::collections::HashMap::new();
        for (name, _) in &mut out {
            let count = self.names.iter().filter(|n| *n == name).count();
            if count > 1 {
                let k = seen.entry(name.clone()).or_insert(0usize);
                *name = format!("{name}[{k}]");
                *k += 1;
            }
        }
        Ok(out)
    }
}

impl Drop for Timestamps {
    fn drop(&mut self) {
        for &pool in &self.pools {
            // SAFETY: owners wait for GPU work before dropping.
            unsafe { self.ctx.device.destroy_query_pool(pool, None) };
        }
    }
}
