//! Debug line lists: skeleton, root trajectory, contacts, target direction;
//! and the vertex buffer the renderer draws them from.

use glam::{Vec3, Vec4};

#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 4],
}

/// Lines for one frame: `depth_tested` are hidden by geometry, `overlay`
/// are drawn on top (a skeleton inside the body stays visible).
#[derive(Clone, Debug, Default)]
pub struct DebugLines {
    pub depth_tested: Vec<LineVertex>,
    pub overlay: Vec<LineVertex>,
}

pub mod colors {
    use glam::Vec4;
    pub const SKELETON: Vec4 = Vec4::new(1.0, 0.85, 0.1, 1.0);
    pub const PAST: Vec4 = Vec4::new(0.35, 0.35, 0.9, 1.0);
    pub const FUTURE: Vec4 = Vec4::new(0.1, 0.8, 0.3, 1.0);
    pub const VELOCITY: Vec4 = Vec4::new(0.9, 0.5, 0.1, 1.0);
    pub const CONTACT: Vec4 = Vec4::new(0.95, 0.15, 0.15, 1.0);
    pub const TARGET: Vec4 = Vec4::new(0.9, 0.1, 0.9, 1.0);
}

impl DebugLines {
    pub fn clear(&mut self) {
        self.depth_tested.clear();
        self.overlay.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.depth_tested.is_empty() && self.overlay.is_empty()
    }

    pub fn line(&mut self, a: Vec3, b: Vec3, color: Vec4) {
        push(&mut self.depth_tested, a, b, color);
    }

    pub fn overlay_line(&mut self, a: Vec3, b: Vec3, color: Vec4) {
        push(&mut self.overlay, a, b, color);
    }

    /// Bones from each joint to its parent, drawn on top, with a small cross per joint.
    pub fn skeleton(&mut self, positions: &[Vec3], parents: &[Option<usize>], color: Vec4) {
        for (i, p) in parents.iter().enumerate() {
            if let Some(p) = p {
                self.overlay_line(positions[*p], positions[i], color);
            }
            for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
                self.overlay_line(positions[i] - axis * 0.01, positions[i] + axis * 0.01, color);
            }
        }
    }

    /// A root trajectory: points (on the ground), facing directions and
    /// velocities per point; points before `current` are the past.
    pub fn trajectory(&mut self, points: &[Vec3], directions: &[Vec3], velocities: &[Vec3], current: usize) {
        for (i, w) in points.windows(2).enumerate() {
            let c = if i < current { colors::PAST } else { colors::FUTURE };
            self.overlay_line(w[0], w[1], c);
        }
        for (i, p) in points.iter().enumerate() {
            let c = if i < current { colors::PAST } else { colors::FUTURE };
            if let Some(d) = directions.get(i) {
                self.overlay_line(*p, *p + d.normalize_or_zero() * 0.12, c);
            }
            if let Some(v) = velocities.get(i) {
                // 0.1 s of travel: short enough to stay between samples.
                self.overlay_line(*p, *p + *v * 0.1, colors::VELOCITY);
            }
        }
    }

    /// A ring on the ground under each paw that is in contact.
    pub fn contacts(&mut self, paws: &[Vec3], in_contact: &[bool]) {
        for (p, &c) in paws.iter().zip(in_contact) {
            if c {
                self.ring(Vec3::new(p.x, 0.003, p.z), 0.035, colors::CONTACT);
            }
        }
    }

    /// An arrow on the ground from `from` along `direction` (length in metres).
    pub fn arrow(&mut self, from: Vec3, direction: Vec3, length_m: f32, color: Vec4) {
        let d = Vec3::new(direction.x, 0.0, direction.z).normalize_or_zero();
        let tip = from + d * length_m;
        let side = Vec3::new(-d.z, 0.0, d.x) * 0.05;
        self.overlay_line(from, tip, color);
        self.overlay_line(tip, tip - d * 0.08 + side, color);
        self.overlay_line(tip, tip - d * 0.08 - side, color);
    }

    pub fn ring(&mut self, center: Vec3, radius_m: f32, color: Vec4) {
        const N: usize = 16;
        for i in 0..N {
            let a0 = i as f32 / N as f32 * std::f32::consts::TAU;
            let a1 = (i + 1) as f32 / N as f32 * std::f32::consts::TAU;
            self.overlay_line(
                center + radius_m * Vec3::new(a0.cos(), 0.0, a0.sin()),
                center + radius_m * Vec3::new(a1.cos(), 0.0, a1.sin()),
                color,
            );
        }
    }
}

fn push(out: &mut Vec<LineVertex>, a: Vec3, b: Vec3, color: Vec4) {
    out.push(LineVertex { position: a.to_array(), color: color.to_array() });
    out.push(LineVertex { position: b.to_array(), color: color.to_array() });
}

/// The vertex buffer of a frame's lines (depth-tested, then overlay),
/// grown when a frame needs more and never shrunk.
pub(crate) struct LineBuffer {
    pub buffer: wgpu::Buffer,
    /// In vertices.
    capacity: usize,
}

impl LineBuffer {
    pub fn new(device: &wgpu::Device) -> LineBuffer {
        let capacity = 4096;
        LineBuffer { buffer: line_buffer(device, capacity), capacity }
    }

    /// Uploads this frame's lines: the depth-tested first, the overlay
    /// right after them.
    pub fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, lines: &DebugLines) {
        let line_count = lines.depth_tested.len() + lines.overlay.len();
        if line_count > self.capacity {
            self.capacity = line_count.next_power_of_two();
            self.buffer = line_buffer(device, self.capacity);
        }
        let (tested, overlay) = (&lines.depth_tested, &lines.overlay);
        if !tested.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytemuck::cast_slice(tested));
        }
        if !overlay.is_empty() {
            let offset = (tested.len() * size_of::<LineVertex>()) as u64;
            queue.write_buffer(&self.buffer, offset, bytemuck::cast_slice(overlay));
        }
    }
}

fn line_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("debug lines"),
        size: (capacity * size_of::<LineVertex>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
