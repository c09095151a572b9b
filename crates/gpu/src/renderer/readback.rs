//! Copying results back from the GPU: the frame's film, counters and
//! timestamps, and the light mesh's masks for tests and tools.

use glam::Vec3;
use lightmesh_core::film::Film;

use super::resources::Buffers;
use super::timing::PassTimer;
use super::{COUNTER_BYTES, GpuRenderer, Plan, PointMask};
use crate::GpuError;

impl GpuRenderer {
    /// The masks of every light point the last frame filled (every cell of
    /// every allocated brick that lies in its level's lattice), for tests
    /// and tools: copies the pool back.
    pub fn mesh_masks(&self) -> Result<Vec<PointMask>, GpuError> {
        let Some(plan) = self.last else {
            return Ok(Vec::new());
        };
        let b = &self.buffers;
        let counters = map_copy(
            &self.device,
            &self.queue,
            b.counters.buffer(),
            COUNTER_BYTES,
        )?;
        let counters: [u32; 4] = bytemuck::pod_read_unaligned(&counters[..16]);
        let bricks = counters[0].min(plan.capacity) as u64;
        if bricks == 0 {
            return Ok(Vec::new());
        }
        let words = plan.words as usize;
        let info = map_copy(
            &self.device,
            &self.queue,
            b.brick_info.buffer(),
            bricks * 16,
        )?;
        let info: Vec<[u32; 4]> = bytemuck::pod_collect_to_vec(&info);
        let pool = map_copy(
            &self.device,
            &self.queue,
            b.pool.buffer(),
            bricks * 64 * words as u64 * 4,
        )?;
        let pool: Vec<u32> = bytemuck::pod_collect_to_vec(&pool);
        let mut out = Vec::with_capacity(bricks as usize * 64);
        for (slot, rec) in info.iter().enumerate() {
            let level = rec[0] as usize;
            let dims = self.last_levels[level];
            for cell in 0..64u32 {
                let c = [
                    rec[1] * 4 + (cell & 3),
                    rec[2] * 4 + ((cell >> 2) & 3),
                    rec[3] * 4 + (cell >> 4),
                ];
                if (0..3).any(|a| c[a] >= dims[a]) {
                    continue;
                }
                let mask = (0..words)
                    .map(|w| pool[(slot * words + w) * 64 + cell as usize])
                    .collect();
                out.push(PointMask {
                    level,
                    cell: c,
                    mask,
                });
            }
        }
        Ok(out)
    }
}

/// Copies the frame's film, counters and timestamps back; returns the film,
/// the counters and the seconds per phase.
pub(super) fn read_frame(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    b: &mut Buffers,
    plan: &Plan,
    film_bytes: u64,
    timer: &PassTimer<'_>,
) -> Result<(Film, [u32; 4], [f64; 4]), GpuError> {
    let query_bytes = timer.query_bytes();
    let readback_bytes = film_bytes + COUNTER_BYTES + query_bytes;
    let readback = b.readback.get(device, readback_bytes);
    let mut copy = device.create_command_encoder(&Default::default());
    copy.copy_buffer_to_buffer(b.film.buffer(), 0, readback, 0, film_bytes);
    copy.copy_buffer_to_buffer(b.counters.buffer(), 0, readback, film_bytes, COUNTER_BYTES);
    if query_bytes > 0 {
        copy.copy_buffer_to_buffer(
            b.query_resolve.buffer(),
            0,
            readback,
            film_bytes + COUNTER_BYTES,
            query_bytes,
        );
    }
    queue.submit([copy.finish()]);
    let data = map_read(device, readback, readback_bytes)?;
    let floats: &[f32] = bytemuck::cast_slice(&data[..film_bytes as usize]);
    let mut film = Film::new(plan.width, plan.height);
    for (px, c) in film.pixels.iter_mut().zip(floats.chunks_exact(3)) {
        *px = Vec3::new(c[0], c[1], c[2]);
    }
    let counters: [u32; 4] = bytemuck::pod_read_unaligned(
        &data[film_bytes as usize..(film_bytes + COUNTER_BYTES) as usize],
    );
    let sums = if query_bytes > 0 {
        let ticks: &[u64] = bytemuck::cast_slice(&data[(film_bytes + COUNTER_BYTES) as usize..]);
        timer.sums(Some(ticks))
    } else {
        timer.sums(None)
    };
    drop(data);
    readback.unmap();
    Ok((film, counters, sums))
}

/// Maps `size` bytes of a MAP_READ buffer and copies them out.
fn map_read(device: &wgpu::Device, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, 0..size, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Wgpu(e.to_string()))?
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    let view = buffer
        .get_mapped_range(0..size)
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    Ok(view.to_vec())
}

/// Copies `size` bytes of `src` into a fresh readback buffer and reads them.
pub(crate) fn map_copy(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    src: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u8>, GpuError> {
    let size = size.next_multiple_of(4);
    let dst = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("copy back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(src, 0, &dst, 0, size);
    queue.submit([enc.finish()]);
    let data = map_read(device, &dst, size)?;
    dst.unmap();
    Ok(data)
}
