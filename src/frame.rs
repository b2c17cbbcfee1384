//! The shape of a pass and the frame recorder.
//!
//! A pass is anything that implements [`Pass`]: a constant name and a `record` that writes
//! its dispatches. A frame is a recipe: a closure that hands passes, in order, to a
//! [`Recorder`], which wraps each in a debug label and a timestamp pair under the pass's
//! name and places a barrier after it, so the next pass sees what it wrote. [`submit`] runs
//! one recipe as one submission and returns the time of each pass. The passes that
//! integrate over many texels or samples split their work into submissions by one helper,
//! [`accumulate`], with one contract.
//!
//! The renderer's recipes ([`crate::render`]) are built from the same steps: the SG frame is
//! table, fit, G-buffers, composite, shade; the reference frames are fit (for the SG
//! reference), G-buffer, then the accumulated reference; the Monte Carlo frame is G-buffer,
//! then the accumulated estimate; the fit alone is one step.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::error::Result;
use crate::gpu::pipeline::compute_barrier;
use crate::gpu::MAX_LOOP_ITERATIONS;
use crate::gpu::{Buffer, Context, Timestamps};
use crate::layouts::ReferenceAccum;

/// A GPU pass, as a frame records it.
pub trait Pass {
    /// The name of its debug label and of its timestamps (`bench frame` prints it).
    const NAME: &'static str;

    /// Records the pass's commands, with the barriers between its own dispatches; the
    /// recorder opens the label and the timing around it and the barrier after it.
    fn record(&self, cmd: &Commands<'_>);
}

/// A command buffer being recorded, with its device.
pub struct Commands<'a> {
    /// The device.
    pub ctx: &'a Context,
    /// The command buffer.
    pub cmd: vk::CommandBuffer,
}

impl Commands<'_> {
    /// A full compute/transfer/host memory barrier: what was written before is visible
    /// to what follows.
    pub fn barrier(&self) {
        compute_barrier(self.ctx, self.cmd);
    }
}

/// Records passes into one command buffer (see the module documentation).
pub struct Recorder<'a> {
    commands: Commands<'a>,
    timestamps: &'a mut Timestamps,
}

impl Recorder<'_> {
    /// Fills `buffer` with zeros (it needs `TRANSFER_DST` usage), with a barrier after it.
    pub fn clear(&mut self, buffer: &Buffer) {
        let Commands { ctx, cmd } = self.commands;
        // SAFETY: cmd is recording; the buffer is alive and not in use by pending work.
        unsafe {
            ctx.device
                .cmd_fill_buffer(cmd, buffer.buffer, 0, vk::WHOLE_SIZE, 0)
        };
        self.commands.barrier();
    }

    /// Records `pass` in its label, timed under its name, with a barrier after it.
    pub fn record<P: Pass>(&mut self, pass: &P) -> Result<()> {
        let Commands { ctx, cmd } = self.commands;
        ctx.begin_label(cmd, P::NAME);
        self.timestamps.begin(cmd, P::NAME)?;
        pass.record(&self.commands);
        self.timestamps.end(cmd);
        self.commands.barrier();
        ctx.end_label(cmd);
        Ok(())
    }
}

/// GPU and host time of one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameTimes {
    /// GPU milliseconds of each pass that ran, in order (timestamp queries); see
    /// [`Timestamps::read`] for the names.
    pub pass_ms: Vec<(String, f64)>,
    /// Host seconds from submit to fence.
    pub wall_s: f64,
}

impl FrameTimes {
    /// The times of `other` after these (frames of several submissions).
    pub fn extend(&mut self, other: FrameTimes) {
        self.pass_ms.extend(other.pass_ms);
        self.wall_s += other.wall_s;
    }
}

/// Records `recipe` into one command buffer, submits it and waits; returns the time of each
/// pass it recorded. `timestamps` is reused across frames (its pools grow as needed).
pub fn submit(
    ctx: &Context,
    timestamps: &mut Timestamps,
    recipe: impl FnOnce(&mut Recorder<'_>) -> Result<()>,
) -> Result<FrameTimes> {
    let wall_s = ctx.submit_and_wait(|cmd| {
        timestamps.reset(cmd);
        let mut recorder = Recorder {
            commands: Commands { ctx, cmd },
            timestamps: &mut *timestamps,
        };
        recipe(&mut recorder)
    })?;
    Ok(FrameTimes {
        pass_ms: timestamps.read()?,
        wall_s,
    })
}

/// Pixel-item terms per submission of [`accumulate`] (about 0.25 s on lavapipe with two
/// cores), so that a 1024 x 512 map over a 512 x 512 image (1.4e11 terms) never runs into
/// a device timeout.
pub const TERMS_PER_CHUNK: u64 = 1 << 26;

/// The items per submission of [`accumulate`] over `pixels` pixels and `items` items: about
/// [`TERMS_PER_CHUNK`] pixel-item terms, at least one item, and at most
/// [`MAX_LOOP_ITERATIONS`] (each invocation loops over its chunk's items).
pub fn chunk_items(pixels: u64, items: u64) -> u64 {
    chunk_items_costing(pixels, items, 1)
}

/// [`chunk_items`] for items that cost `cost` (>= 1; 0 counts as 1) loop iterations and
/// pixel-item terms each (the full model's texels loop over the fabric's tangent samples):
/// about [`TERMS_PER_CHUNK`] terms and at most [`MAX_LOOP_ITERATIONS`] iterations per
/// invocation, at least one item.
pub fn chunk_items_costing(pixels: u64, items: u64, cost: u64) -> u64 {
    let cost = cost.max(1);
    let loop_bound = (MAX_LOOP_ITERATIONS as u64 / cost).max(1);
    (TERMS_PER_CHUNK / pixels.max(1).saturating_mul(cost)).clamp(1, items.clamp(1, loop_bound))
}

/// The per-pixel compensated sums a chunked pass adds to ([`accumulate`]): one
/// [`ReferenceAccum`] per pixel, RGB and coverage with their Kahan compensation.
pub struct Accumulator {
    /// The sums (bound by the passes that add to them).
    pub buffer: Buffer,
    pixels: u64,
}

impl Accumulator {
    /// Sums for `pixels` pixels, named `name`.
    pub fn new(ctx: &Arc<Context>, name: &str, pixels: u64) -> Result<Self> {
        let buffer = Buffer::new(
            ctx,
            name,
            pixels.max(1) * std::mem::size_of::<ReferenceAccum>() as u64,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )?;
        Ok(Accumulator { buffer, pixels })
    }

    /// The sums after the last submission: RGB and coverage (1 where a pass covered the
    /// pixel; 0 and the background elsewhere).
    pub fn result(&self) -> Result<Vec<[f32; 4]>> {
        let accum: Vec<ReferenceAccum> = self.buffer.read()?;
        Ok(accum
            .iter()
            .take(self.pixels as usize)
            .map(|a| a.sum)
            .collect())
    }
}

/// The one contract of the passes that add up many items per pixel (the reference's texels,
/// Monte Carlo's samples) into `accum`: it is cleared on the GPU first, so every run
/// integrates anew; items `0..items` are split into consecutive chunks of [`chunk_items`],
/// each recorded by the pass `chunk(first, count)` builds, one submission each;
/// `progress(done, items)` is called after each. Returns the pass's GPU milliseconds summed
/// over the chunks (under its name) and the host seconds.
pub fn accumulate<P: Pass>(
    ctx: &Context,
    timestamps: &mut Timestamps,
    accum: &Accumulator,
    items: u64,
    chunk: impl Fn(u64, u64) -> P,
    progress: impl FnMut(u64, u64),
) -> Result<FrameTimes> {
    accumulate_costing(ctx, timestamps, accum, items, 1, chunk, progress)
}

/// [`accumulate`] over items that cost `cost` loop iterations each in the shader
/// ([`chunk_items_costing`]).
pub fn accumulate_costing<P: Pass>(
    ctx: &Context,
    timestamps: &mut Timestamps,
    accum: &Accumulator,
    items: u64,
    cost: u64,
    chunk: impl Fn(u64, u64) -> P,
    mut progress: impl FnMut(u64, u64),
) -> Result<FrameTimes> {
    let size = chunk_items_costing(accum.pixels, items, cost);
    let (mut gpu_ms, mut wall_s) = (0.0, 0.0);
    let mut first = 0;
    loop {
        let count = size.min(items - first);
        let t = submit(ctx, timestamps, |rec| {
            if first == 0 {
                rec.clear(&accum.buffer);
            }
            if count > 0 {
                rec.record(&chunk(first, count))?;
            }
            Ok(())
        })?;
        gpu_ms += t.pass_ms.iter().map(|p| p.1).sum::<f64>();
        wall_s += t.wall_s;
        first += count;
        progress(first, items);
        if first >= items {
            break;
        }
    }
    Ok(FrameTimes {
        pass_ms: vec![(P::NAME.to_string(), gpu_ms)],
        wall_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_respect_the_loop_limit_and_the_term_budget() {
        // A small image: the loop limit binds.
        assert_eq!(chunk_items(64, 1 << 20), MAX_LOOP_ITERATIONS as u64);
        // A large image: the term budget binds.
        assert_eq!(
            chunk_items(512 * 512, 1 << 20),
            TERMS_PER_CHUNK / (512 * 512)
        );
        // Fewer items than either bound: one chunk.
        assert_eq!(chunk_items(64, 100), 100);
        // Degenerate sizes still make progress.
        assert_eq!(chunk_items(0, 0), 1);
        assert_eq!(chunk_items(u64::MAX, 5), 1);
        // Items of several loop iterations each: the loop bound divides by the cost.
        assert_eq!(
            chunk_items_costing(64, 1 << 20, 257),
            MAX_LOOP_ITERATIONS as u64 / 257
        );
        assert_eq!(
            chunk_items_costing(64, 1 << 20, 0),
            chunk_items(64, 1 << 20)
        );
        assert_eq!(chunk_items_costing(64, 1 << 20, u64::MAX), 1);
    }
}
