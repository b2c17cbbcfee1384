//! GPU timestamps around passes.

use std::sync::Arc;

use ash::vk;

use super::Context;
use crate::error::Result;

/// A query pool with a begin/end pair per named pass.
pub struct Timestamps {
    ctx: Arc<Context>,
    pool: vk::QueryPool,
    capacity: u32,
    names: Vec<String>,
}

impl Timestamps {
    /// A pool for up to `passes` timed passes.
    pub fn new(ctx: &Arc<Context>, passes: u32) -> Result<Self> {
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(passes * 2);
        // SAFETY: valid device.
        let pool = unsafe { ctx.device.create_query_pool(&info, None) }?;
        ctx.name(pool, "pass timestamps");
        Ok(Timestamps {
            ctx: ctx.clone(),
            pool,
            capacity: passes,
            names: Vec::new(),
        })
    }

    /// Records the pool reset; call once at the start of the command buffer.
    pub fn reset(&mut self, cmd: vk::CommandBuffer) {
        self.names.clear();
        // SAFETY: cmd is recording; the pool is not in use by pending work.
        unsafe {
            self.ctx
                .device
                .cmd_reset_query_pool(cmd, self.pool, 0, self.capacity * 2)
        };
    }

    /// Records the start of pass `name`.
    pub fn begin(&mut self, cmd: vk::CommandBuffer, name: &str) {
        assert!(
            (self.names.len() as u32) < self.capacity,
            "timestamp pool full"
        );
        let q = self.names.len() as u32 * 2;
        self.names.push(name.to_string());
        // SAFETY: cmd is recording; the query was reset.
        unsafe {
            self.ctx.device.cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                self.pool,
                q,
            )
        };
    }

    /// Records the end of the pass begun last.
    pub fn end(&mut self, cmd: vk::CommandBuffer) {
        let q = (self.names.len() as u32 - 1) * 2 + 1;
        // SAFETY: cmd is recording; the query was reset.
        unsafe {
            self.ctx.device.cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                self.pool,
                q,
            )
        };
    }

    /// Reads the pass durations in milliseconds, after the submission completed.
    pub fn read(&self) -> Result<Vec<(String, f64)>> {
        let n = self.names.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut raw = vec![0u64; n * 2];
        // SAFETY: the submission that wrote these queries has completed.
        unsafe {
            self.ctx.device.get_query_pool_results(
                self.pool,
                0,
                &mut raw,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }?;
        let period = self.ctx.properties.limits.timestamp_period as f64;
        Ok(self
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let ticks = raw[2 * i + 1].saturating_sub(raw[2 * i]);
                (name.clone(), ticks as f64 * period * 1e-6)
            })
            .collect())
    }
}

impl Drop for Timestamps {
    fn drop(&mut self) {
        // SAFETY: owners wait for GPU work before dropping.
        unsafe { self.ctx.device.destroy_query_pool(self.pool, None) };
    }
}
