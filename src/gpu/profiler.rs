//! GPU timestamps around named passes.
//!
//! Write timestamps *outside* render passes: inside a multiview pass one timestamp
//! takes one query per view (lavapipe and the spec agree), which would overrun the pool.

use std::sync::Arc;

use anyhow::{bail, Context, Result};
use ash::vk;

use super::device::Device;

/// One measured pass.
#[derive(Clone, Debug)]
pub struct PassTiming {
    pub name: String,
    pub ms: f64,
    /// The device's clock when the pass ended (ticks, within the valid
    /// bits): mapped to the CPU's clock by `gpu::device_clock`.
    pub end_ticks: u64,
}

pub struct Profiler {
    pub pool: vk::QueryPool,
    capacity: u32,
    /// (name, begin query, end query); end is None while a scope is open.
    scopes: Vec<(String, u32, Option<u32>)>,
    next_query: u32,
    /// Milliseconds per tick.
    ms_per_tick: f64,
    valid_mask: u64,
    device: Arc<Device>,
}

impl Profiler {
    /// A pool for up to `max_passes` passes (two queries each).
    pub fn new(device: &Arc<Device>, max_passes: u32) -> Result<Self> {
        let info = device.info();
        if info.timestamp_valid_bits == 0 {
            bail!("{}: the queue has no timestamp support", info.name);
        }
        let capacity = max_passes * 2;
        let pool_info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(capacity);
        let pool = unsafe { device.raw.create_query_pool(&pool_info, None) }
            .context("vkCreateQueryPool(timestamps)")?;
        device.set_name(pool, "profiler timestamps");
        let valid_mask = if info.timestamp_valid_bits >= 64 {
            u64::MAX
        } else {
            (1u64 << info.timestamp_valid_bits) - 1
        };
        Ok(Profiler {
            pool,
            capacity,
            scopes: Vec::new(),
            next_query: 0,
            // timestampPeriod is nanoseconds per tick (1.0 on lavapipe).
            ms_per_tick: info.timestamp_period as f64 / 1.0e6,
            valid_mask,
            device: device.clone(),
        })
    }

    /// Resets the queries for a new frame; record before any scope, outside a render pass.
    pub fn begin_frame(&mut self, cmd: vk::CommandBuffer) {
        unsafe {
            self.device
                .raw
                .cmd_reset_query_pool(cmd, self.pool, 0, self.capacity)
        };
        self.scopes.clear();
        self.next_query = 0;
    }

    fn write(&mut self, cmd: vk::CommandBuffer) -> Result<u32> {
        if self.next_query >= self.capacity {
            bail!(
                "profiler: more than {} timestamps in one frame",
                self.capacity
            );
        }
        let q = self.next_query;
        self.next_query += 1;
        // ALL_COMMANDS: the timestamp waits for everything recorded before it.
        unsafe {
            self.device.raw.cmd_write_timestamp2(
                cmd,
                vk::PipelineStageFlags2::ALL_COMMANDS,
                self.pool,
                q,
            )
        };
        Ok(q)
    }

    /// Timestamp before pass `name` (outside any render pass).
    pub fn begin(&mut self, cmd: vk::CommandBuffer, name: &str) -> Result<()> {
        let q = self.write(cmd)?;
        self.scopes.push((name.to_owned(), q, None));
        Ok(())
    }

    /// Timestamp after the innermost open pass.
    pub fn end(&mut self, cmd: vk::CommandBuffer) -> Result<()> {
        let q = self.write(cmd)?;
        let scope = self
            .scopes
            .iter_mut()
            .rev()
            .find(|s| s.2.is_none())
            .context("profiler: end() without begin()")?;
        scope.2 = Some(q);
        Ok(())
    }

    /// Waits for the frame's queries and returns each pass in milliseconds.
    pub fn results(&self) -> Result<Vec<PassTiming>> {
        Ok(self.read(true)?.unwrap_or_default())
    }

    /// The frame's passes if its queries are all written, without waiting
    /// (None while the GPU is still on the frame).
    pub fn try_results(&self) -> Result<Option<Vec<PassTiming>>> {
        self.read(false)
    }

    fn read(&self, wait: bool) -> Result<Option<Vec<PassTiming>>> {
        if self.next_query == 0 {
            return Ok(Some(Vec::new()));
        }
        let mut ticks = vec![0u64; self.next_query as usize];
        let flags = match wait {
            true => vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            false => vk::QueryResultFlags::TYPE_64,
        };
        match unsafe {
            self.device
                .raw
                .get_query_pool_results(self.pool, 0, &mut ticks, flags)
        } {
            Ok(()) => {}
            Err(vk::Result::NOT_READY) if !wait => return Ok(None),
            Err(e) => return Err(e).context("vkGetQueryPoolResults(timestamps)"),
        }
        self.scopes
            .iter()
            .map(|(name, begin, end)| {
                let end = end.with_context(|| format!("profiler: pass {name:?} never ended"))?;
                let t0 = ticks[*begin as usize] & self.valid_mask;
                let t1 = ticks[end as usize] & self.valid_mask;
                // Wrapping sub handles a counter that wrapped within the valid bits.
                let delta = t1.wrapping_sub(t0) & self.valid_mask;
                Ok(PassTiming {
                    name: name.clone(),
                    ms: delta as f64 * self.ms_per_tick,
                    end_ticks: t1,
                })
            })
            .collect::<Result<Vec<_>>>()
            .map(Some)
    }
}

impl Drop for Profiler {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_query_pool(self.pool, None) };
    }
}
