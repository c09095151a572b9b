//! Timing a frame's passes: a pair of timestamp queries per pass where the
//! adapter has them, else the CPU clock around each phase submitted alone.

use std::time::Instant;

use super::resources::Grow;
use super::{GpuRenderer, Plan};
use crate::GpuError;

/// Phase of each pair of queries, and the CPU clock's sums.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Phase {
    GBuffer,
    Maps,
    Fill,
    Shade,
}

/// The timing of one frame's passes: the phase of each pair of queries (the
/// query set where the adapter has timestamps) and the CPU clock's sums.
pub(super) struct PassTimer<'a> {
    device: &'a wgpu::Device,
    queue: &'a wgpu::Queue,
    query_set: Option<&'a wgpu::QuerySet>,
    timestamps: bool,
    phases: Vec<Phase>,
    cpu: [f64; 4],
}

impl GpuRenderer {
    /// A query set large enough for `plan`'s passes, where timestamps are on.
    pub(super) fn ensure_query_set(&mut self, plan: &Plan) {
        let device = &self.device;
        // Timestamps: G-buffer, retrace, touch, per batch (maps, fill), shade.
        let queries = 2 * (4 + 2 * plan.batches);
        if self.timestamps && self.query_set.as_ref().is_none_or(|(n, _)| *n < queries) {
            self.query_set = Some((
                queries,
                device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("phases"),
                    ty: wgpu::QueryType::Timestamp,
                    count: queries,
                }),
            ));
        }
    }
}

impl<'a> PassTimer<'a> {
    /// A timer over `query_set` where `timestamps` is on, else the CPU clock.
    pub(super) fn new(
        device: &'a wgpu::Device,
        queue: &'a wgpu::Queue,
        query_set: &'a Option<(u32, wgpu::QuerySet)>,
        timestamps: bool,
    ) -> Self {
        let qs = query_set.as_ref().filter(|_| timestamps).map(|(_, q)| q);
        Self {
            device,
            queue,
            query_set: qs,
            timestamps,
            phases: Vec::new(),
            cpu: [0f64; 4],
        }
    }

    /// Starts a pass of `phase`; returns the index of its first query.
    pub(super) fn begin(&mut self, phase: Phase) -> u32 {
        let q = self.phases.len() as u32 * 2;
        self.phases.push(phase);
        q
    }

    /// A compute pass's timestamp writes at queries `begin` and `end`.
    pub(super) fn compute_writes(
        &self,
        begin: Option<u32>,
        end: Option<u32>,
    ) -> Option<wgpu::ComputePassTimestampWrites<'a>> {
        self.query_set
            .map(|query_set| wgpu::ComputePassTimestampWrites {
                query_set,
                beginning_of_pass_write_index: begin,
                end_of_pass_write_index: end,
            })
    }

    /// A render pass's timestamp writes at queries `begin` and `end`, if any.
    pub(super) fn render_writes(
        &self,
        begin: Option<u32>,
        end: Option<u32>,
    ) -> Option<wgpu::RenderPassTimestampWrites<'a>> {
        self.query_set
            .filter(|_| begin.is_some() || end.is_some())
            .map(|query_set| wgpu::RenderPassTimestampWrites {
                query_set,
                beginning_of_pass_write_index: begin,
                end_of_pass_write_index: end,
            })
    }

    /// Without timestamps each phase is submitted and waited for alone.
    pub(super) fn cut(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        phase: Phase,
    ) -> Result<(), GpuError> {
        if self.timestamps {
            return Ok(());
        }
        let done = std::mem::replace(
            encoder,
            self.device.create_command_encoder(&Default::default()),
        );
        let t = Instant::now();
        self.queue.submit([done.finish()]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Wgpu(e.to_string()))?;
        self.cpu[phase as usize] += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Queries written so far.
    fn used(&self) -> u32 {
        self.phases.len() as u32 * 2
    }

    /// Resolves the queries written into `resolve`, where timestamps are on.
    pub(super) fn resolve(&self, encoder: &mut wgpu::CommandEncoder, resolve: &mut Grow) {
        let used = self.used();
        if let Some(qs) = self.query_set {
            let resolve = resolve.get(self.device, used as u64 * 8);
            encoder.resolve_query_set(qs, 0..used, resolve, 0);
        }
    }

    /// Bytes of the resolved queries to read back (none without timestamps).
    pub(super) fn query_bytes(&self) -> u64 {
        if self.query_set.is_some() {
            self.used() as u64 * 8
        } else {
            0
        }
    }

    /// Seconds per phase: from the queries' `ticks` where read back, else
    /// the CPU clock's sums.
    pub(super) fn sums(&self, ticks: Option<&[u64]>) -> [f64; 4] {
        let mut sums = [0f64; 4];
        if let Some(ticks) = ticks {
            let period = self.queue.get_timestamp_period() as f64 * 1e-9;
            for (k, ph) in self.phases.iter().enumerate() {
                let dt = ticks[2 * k + 1].saturating_sub(ticks[2 * k]);
                sums[*ph as usize] += dt as f64 * period;
            }
        } else {
            sums = self.cpu;
        }
        sums
    }
}
