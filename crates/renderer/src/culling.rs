//! Per-frame culling and sorting: which instances of each draw the camera
//! sees (front to back, split into full and reduced detail, and back to
//! front for blended surfaces), which cast into each shadow map, and the
//! order of the blended primitives; with the frame's palette and instance
//! list buffers they are uploaded to.

use glam::{Mat4, Vec3};

use crate::frame::FrameData;
use crate::instances::{BoundingSphere, FrameStats, Frustum, MAX_INSTANCES, palette_sphere};
use crate::layouts::{Layouts, PALETTE_ROW_MATRICES, PaletteStorage};
use crate::mesh_kind::Alpha;
use crate::upload::{GpuModel, LEVELS};

/// Where one [`ModelDraw`](crate::ModelDraw)'s instance lists are in the frame's instance
/// buffer (each entry: the first palette slot of one instance).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DrawLists {
    /// Visible instances, front to back (opaque: near dogs hide far ones
    /// before those are shaded), by level of detail: `levels[0]` at full
    /// detail, then `levels[1]` small enough on screen for the reduced
    /// level (or beyond the triangle budget), then `levels[2]` coarse
    /// (beyond the budget at the reduced level too).
    pub visible: u32,
    pub visible_count: u32,
    pub levels: [u32; LEVELS],
    /// The same, back to front (only for models with blended primitives).
    pub back_to_front: u32,
    /// Instances inside the focus's shadow map's box, then inside the
    /// crowd's, each by level of detail as the visible ones.
    pub shadow: [u32; 2],
    pub shadow_levels: [[u32; LEVELS]; 2],
    /// The nearest visible instance's first palette slot.
    pub nearest: u32,
    /// Instances of this draw in the frame's sphere scratch.
    pub spheres: u32,
    pub instances: u32,
    /// The draw's first slot in the frame's palette buffer.
    pub base: u32,
    /// Matrices per instance.
    pub palette_len: u32,
}

/// The frame's palettes (all instances of all draws, one storage buffer)
/// and instance lists (one vertex buffer), grown when a frame needs more
/// and never shrunk, with the CPU scratch that fills them.
pub(crate) struct InstanceBuffers {
    palette: PaletteMemory,
    /// In matrices.
    palette_capacity: usize,
    pub palette_bind_group: wgpu::BindGroup,
    pub list: wgpu::Buffer,
    /// In entries.
    list_capacity: usize,
    /// The most palette matrices a frame may hold (the storage binding or texture size limit).
    max_matrices: usize,
    lists: Vec<u32>,
    pub draws: Vec<DrawLists>,
    /// (squared distance to the eye, first palette slot, level of detail)
    /// of visible instances.
    order: Vec<(f32, u32, u8)>,
    spheres: Vec<BoundingSphere>,
    /// The level each instance (as in `spheres`) is drawn at in the scene
    /// pass; [`NOT_VISIBLE`] outside the view.
    levels: Vec<u8>,
    clamp_warned: bool,
}

/// What the camera sees and what is small on screen.
pub(crate) struct CullView {
    pub frustum: Frustum,
    /// Projected radius in target pixels = radius · this / distance.
    pub px_per_radian: f32,
    /// Instances whose projected radius is below this draw the reduced
    /// level of detail; 0: never.
    pub lod_radius_px: f32,
    /// The most character triangles the scene pass should draw: nearest
    /// first, an instance takes the finest level that still fits (never
    /// finer than its size allows, and at least the coarse one). `None`:
    /// no budget, and no coarse level.
    pub triangle_budget: Option<u32>,
}

/// An instance outside the camera's view (in [`InstanceBuffers`]' levels).
const NOT_VISIBLE: u8 = u8::MAX;

impl CullView {
    /// For a target `target_height` pixels high.
    pub fn new(
        frame: &FrameData,
        view_proj: Mat4,
        target_height: u32,
        lod_radius_px: f32,
        triangle_budget: Option<u32>,
    ) -> CullView {
        CullView {
            frustum: Frustum::from_view_proj(view_proj),
            px_per_radian: frame.camera.proj.y_axis.y.abs() * target_height as f32 * 0.5,
            lod_radius_px,
            triangle_budget,
        }
    }
}

impl InstanceBuffers {
    pub fn new(device: &wgpu::Device, layouts: &Layouts) -> InstanceBuffers {
        let max_matrices = layouts.palette_storage.max_matrices(device);
        let palette_capacity = 64;
        let (palette, palette_bind_group) = palette_buffer(device, layouts, palette_capacity);
        let list_capacity = 256;
        InstanceBuffers {
            palette,
            palette_capacity,
            palette_bind_group,
            list: list_buffer(device, list_capacity),
            list_capacity,
            max_matrices,
            lists: Vec::new(),
            draws: Vec::new(),
            order: Vec::new(),
            spheres: Vec::new(),
            levels: Vec::new(),
            clamp_warned: false,
        }
    }

    /// Makes room for `matrices` palette matrices (doubling; the contents go).
    fn reserve_palette(&mut self, device: &wgpu::Device, layouts: &Layouts, matrices: usize) {
        if matrices > self.palette_capacity {
            self.palette_capacity = matrices.next_power_of_two().min(self.max_matrices).max(matrices);
            (self.palette, self.palette_bind_group) = palette_buffer(device, layouts, self.palette_capacity);
        }
    }

    /// Uploads the lists built this frame (growing the buffer if needed).
    pub fn upload_lists(&mut self, device: &wgpu::Device, queue: &wgpu::Queue) {
        if self.lists.len() > self.list_capacity {
            self.list_capacity = self.lists.len().next_power_of_two();
            self.list = list_buffer(device, self.list_capacity);
        }
        if !self.lists.is_empty() {
            queue.write_buffer(&self.list, 0, bytemuck::cast_slice(&self.lists));
        }
    }

    /// Uploads every draw's palettes (within the capacity) into the frame's
    /// palette buffer and lists the instances the camera sees, nearest
    /// first; returns the counts and the shadow map's radius.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layouts: &Layouts,
        models: &[GpuModel],
        frame: &FrameData,
        view: &CullView,
    ) -> FrameStats {
        self.draws.clear();
        self.lists.clear();
        self.spheres.clear();
        self.levels.clear();
        let mut stats = FrameStats::default();
        let mut budget_left = view.triangle_budget.unwrap_or(u32::MAX);
        let (mut matrices, mut budget) = (0usize, MAX_INSTANCES);
        for draw in frame.models {
            let Some(m) = models.get(draw.model.0) else {
                self.draws.push(DrawLists::default());
                continue;
            };
            let asked = draw.palettes.len() / m.palette_len;
            let fit = asked.min(budget).min((self.max_matrices - matrices) / m.palette_len);
            stats.clamped += (asked - fit) as u32;
            budget -= fit;
            self.draws.push(DrawLists {
                base: matrices as u32,
                instances: fit as u32,
                palette_len: m.palette_len as u32,
                ..Default::default()
            });
            matrices += fit * m.palette_len;
        }
        if stats.clamped > 0 && !self.clamp_warned {
            tracing::warn!(clamped = stats.clamped, max = MAX_INSTANCES, "more instances than the renderer draws");
        }
        self.clamp_warned = stats.clamped > 0;
        self.reserve_palette(device, layouts, matrices);

        let (focus, focus_radius) = frame.shadow_focus;
        let reach = frame.shadow_reach_m;
        let (camera, px_per_radian, lod_px) = (&view.frustum, view.px_per_radian, view.lod_radius_px);
        stats.shadow_radius_m = focus_radius;
        for (draw, lists) in frame.models.iter().zip(self.draws.iter_mut()) {
            let Some(m) = models.get(draw.model.0) else { continue };
            let n = lists.instances as usize * m.palette_len;
            if n > 0 {
                self.palette.write(queue, lists.base as usize, &draw.palettes[..n]);
            }
            lists.spheres = self.spheres.len() as u32;
            self.order.clear();
            for (i, palette) in draw.palettes[..n].chunks_exact(m.palette_len).enumerate() {
                let sphere = draw.bounds.get(i).copied().or_else(|| palette_sphere(&m.slot_spheres, palette));
                // A palette that is not finite draws nothing.
                let sphere = sphere.unwrap_or(BoundingSphere::new(Vec3::ZERO, f32::NEG_INFINITY));
                self.spheres.push(sphere);
                self.levels.push(NOT_VISIBLE);
                if camera.intersects(&sphere) {
                    let slot = lists.base + (i * m.palette_len) as u32;
                    let d2 = (sphere.center - frame.camera.eye).length_squared();
                    let small = sphere.radius * px_per_radian < lod_px * d2.sqrt();
                    self.order.push((d2, slot, small as u8));
                    let needs = (sphere.center - focus).length() + sphere.radius;
                    if needs <= reach {
                        stats.shadow_radius_m = stats.shadow_radius_m.max(needs);
                    }
                }
            }
            self.order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
            let triangles = m.level_triangles();
            for o in self.order.iter_mut() {
                let mut level = o.2 as usize;
                while view.triangle_budget.is_some() && level + 1 < LEVELS && triangles[level] > budget_left {
                    level += 1;
                }
                budget_left = budget_left.saturating_sub(triangles[level]);
                stats.triangles += triangles[level];
                o.2 = level as u8;
            }
            lists.visible = self.lists.len() as u32;
            lists.visible_count = self.order.len() as u32;
            lists.nearest = self.order.first().map_or(lists.base, |o| o.1);
            for level in 0..LEVELS {
                let before = self.lists.len();
                self.lists.extend(self.order.iter().filter(|o| o.2 as usize == level).map(|o| o.1));
                lists.levels[level] = (self.lists.len() - before) as u32;
            }
            for o in &self.order {
                let instance = lists.spheres as usize + ((o.1 - lists.base) / lists.palette_len) as usize;
                self.levels[instance] = o.2;
            }
            stats.lod += lists.visible_count - lists.levels[0];
            stats.coarse += lists.levels[2];
            lists.back_to_front = lists.visible;
            if m.has_blend {
                lists.back_to_front = self.lists.len() as u32;
                self.lists.extend(self.order.iter().rev().map(|o| o.1));
            }
            stats.instances += lists.instances;
            stats.drawn += lists.visible_count;
        }
        stats
    }

    /// Lists, per draw, the instances inside the box `light` of shadow map
    /// `layer`, by level of detail: each at `level` if given, else at its
    /// scene level (the coarse level for those outside the view); returns
    /// how many.
    pub fn cull_shadow_casters(&mut self, light: &Frustum, layer: usize, level: Option<usize>) -> u32 {
        let mut casters = 0;
        for lists in self.draws.iter_mut() {
            lists.shadow[layer] = self.lists.len() as u32;
            let range = lists.spheres as usize..(lists.spheres + lists.instances) as usize;
            let (spheres, levels) = (&self.spheres[range.clone()], &self.levels[range]);
            for l in 0..LEVELS {
                let before = self.lists.len();
                for (i, (sphere, &seen)) in spheres.iter().zip(levels).enumerate() {
                    let at = level.unwrap_or(if seen == NOT_VISIBLE { LEVELS - 1 } else { seen as usize });
                    if at == l && light.intersects(sphere) {
                        self.lists.push(lists.base + i as u32 * lists.palette_len);
                    }
                }
                lists.shadow_levels[layer][l] = (self.lists.len() - before) as u32;
            }
            casters += lists.shadow_levels[layer].iter().sum::<u32>();
        }
        casters
    }
}

/// The frame's palettes on the GPU, as [`PaletteStorage`] says.
enum PaletteMemory {
    Buffer(wgpu::Buffer),
    Texture(wgpu::Texture),
}

impl PaletteMemory {
    /// Writes `matrices` from palette slot `first` on.
    fn write(&self, queue: &wgpu::Queue, first: usize, matrices: &[Mat4]) {
        match self {
            PaletteMemory::Buffer(buffer) => {
                queue.write_buffer(buffer, (first * size_of::<Mat4>()) as u64, bytemuck::cast_slice(matrices));
            }
            PaletteMemory::Texture(texture) => {
                // Rows of PALETTE_ROW_MATRICES: the part of the first row
                // from `first`, whole rows, then the start of the last row.
                let (mut slot, mut rest) = (first, matrices);
                while !rest.is_empty() {
                    let column = slot % PALETTE_ROW_MATRICES;
                    let rows = if column == 0 { (rest.len() / PALETTE_ROW_MATRICES).max(1) } else { 1 };
                    let width = if rows > 1 || rest.len() >= PALETTE_ROW_MATRICES - column {
                        PALETTE_ROW_MATRICES - column
                    } else {
                        rest.len()
                    };
                    let n = width * rows;
                    write_palette_rows(queue, texture, slot, width, rows, &rest[..n]);
                    (slot, rest) = (slot + n, &rest[n..]);
                }
            }
        }
    }
}

/// `rows` rows of `width` matrices at slot `slot` (its column and row) of the palette texture.
fn write_palette_rows(
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
    slot: usize,
    width: usize,
    rows: usize,
    m: &[Mat4],
) {
    queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d {
                x: (slot % PALETTE_ROW_MATRICES * 4) as u32,
                y: (slot / PALETTE_ROW_MATRICES) as u32,
                z: 0,
            },
            aspect: wgpu::TextureAspect::All,
        },
        bytemuck::cast_slice(m),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some((width * size_of::<Mat4>()) as u32),
            rows_per_image: Some(rows as u32),
        },
        wgpu::Extent3d { width: width as u32 * 4, height: rows as u32, depth_or_array_layers: 1 },
    );
}

fn palette_buffer(device: &wgpu::Device, layouts: &Layouts, matrices: usize) -> (PaletteMemory, wgpu::BindGroup) {
    let bind_group = |resource| {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("palettes"),
            layout: &layouts.palette,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource }],
        })
    };
    match layouts.palette_storage {
        PaletteStorage::Buffer => {
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("palettes"),
                size: (matrices.max(1) * size_of::<Mat4>()) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let group = bind_group(buffer.as_entire_binding());
            (PaletteMemory::Buffer(buffer), group)
        }
        PaletteStorage::Texture => {
            let rows = matrices.max(1).div_ceil(PALETTE_ROW_MATRICES) as u32;
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("palettes"),
                size: wgpu::Extent3d { width: PALETTE_ROW_MATRICES as u32 * 4, height: rows, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba32Float,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
            let group = bind_group(wgpu::BindingResource::TextureView(&view));
            (PaletteMemory::Texture(texture), group)
        }
    }
}

fn list_buffer(device: &wgpu::Device, entries: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("instances"),
        size: (entries.max(1) * size_of::<u32>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Blended primitives back to front by the distance of their centroids in
/// their draw's nearest visible instance: (squared distance, draw,
/// primitive). Its capacity covers every model's blended primitives, so
/// frames do not allocate.
#[derive(Default)]
pub(crate) struct BlendOrder(Vec<(f32, u32, u32)>);

impl BlendOrder {
    /// Makes room for `model`'s blended primitives.
    pub fn reserve_for(&mut self, model: &GpuModel) {
        let total_blended = self.0.capacity() + model.blended_primitives();
        self.0.reserve_exact(total_blended);
    }

    /// Sorts this frame's blended primitives (each drawn for all instances
    /// of its draw, those back to front).
    pub fn sort(&mut self, frame: &FrameData, models: &[GpuModel], draws: &[DrawLists]) {
        self.0.clear();
        for (d, (draw, lists)) in frame.models.iter().zip(draws).enumerate() {
            let Some(m) = models.get(draw.model.0).filter(|m| m.has_blend && lists.visible_count > 0) else {
                continue;
            };
            let first = (lists.nearest - lists.base) as usize;
            let palette = &draw.palettes[first..first + m.palette_len];
            for (i, p) in m.primitives.iter().enumerate().filter(|(_, p)| p.kind.alpha == Alpha::Blend) {
                let c = palette.get(p.anchor).map_or(p.centroid, |slot| slot.transform_point3(p.centroid));
                self.0.push(((c - frame.camera.eye).length_squared(), d as u32, i as u32));
            }
        }
        self.0.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    }

    pub fn entries(&self) -> &[(f32, u32, u32)] {
        &self.0
    }
}
