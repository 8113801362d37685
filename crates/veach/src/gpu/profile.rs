//! Per-stage GPU timing with timestamp queries (where the adapter has TIMESTAMP_QUERY): each
//! stage runs in its own compute pass whose beginning and end are timestamped.

use super::GpuContext;
use crate::error::Result;

/// Accumulates GPU seconds per named stage.
pub struct Profiler {
    query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    capacity: u32,
    used: Vec<&'static str>,
    /// (stage, seconds) in first-seen order.
    pub totals: Vec<(&'static str, f64)>,
    period_ns: f64,
}

impl Profiler {
    /// A profiler for up to `capacity` timed passes per submission, or `None` when the adapter
    /// lacks timestamp queries.
    pub fn new(ctx: &GpuContext, capacity: u32) -> Option<Self> {
        if !ctx.features.contains(wgpu::Features::TIMESTAMP_QUERY) {
            return None;
        }
        let query_set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("profiler"),
            ty: wgpu::QueryType::Timestamp,
            count: 2 * capacity,
        });
        let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("profiler resolve"),
            size: u64::from(2 * capacity) * 8,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Some(Profiler {
            query_set,
            resolve,
            capacity,
            used: Vec::new(),
            totals: Vec::new(),
            period_ns: f64::from(ctx.queue.get_timestamp_period()),
        })
    }

    /// Timestamp writes for the next pass, named `stage` (`None` when full).
    pub fn writes(&mut self, stage: &'static str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let k = self.used.len() as u32;
        if k >= self.capacity {
            return None;
        }
        self.used.push(stage);
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &self.query_set,
            beginning_of_pass_write_index: Some(2 * k),
            end_of_pass_write_index: Some(2 * k + 1),
        })
    }

    /// Records the resolve of this submission's queries.
    pub fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        let n = self.used.len() as u32;
        if n > 0 {
            enc.resolve_query_set(&self.query_set, 0..2 * n, &self.resolve, 0);
        }
    }

    /// After the submission completed: adds its stage times to the totals.
    pub async fn collect(&mut self, ctx: &GpuContext) -> Result<()> {
        if self.used.is_empty() {
            return Ok(());
        }
        let ts: Vec<u64> = ctx.read_buffer_async(&self.resolve).await?;
        for (k, stage) in self.used.drain(..).enumerate() {
            let dt = ts[2 * k + 1].saturating_sub(ts[2 * k]) as f64 * self.period_ns * 1e-9;
            match self.totals.iter_mut().find(|(s, _)| *s == stage) {
                Some((_, t)) => *t += dt,
                None => self.totals.push((stage, dt)),
            }
        }
        Ok(())
    }
}
