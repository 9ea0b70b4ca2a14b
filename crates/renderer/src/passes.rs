//! The frame's render passes, in the order `Renderer::render` records
//! them: the shadow maps, the scene (characters, ground, sky, blended
//! surfaces and debug lines in one pass, multisampled and resolved), and
//! the upscale of a reduced-size scene into the caller's view.

use crate::culling::{BlendOrder, InstanceBuffers};
use crate::frame::FrameData;
use crate::globals::Globals;
use crate::mesh_kind::{OPAQUE_KINDS, casts_masked};
use crate::pipelines::Pipelines;
use crate::settings::SkyStyle;
use crate::targets::Targets;
use crate::terrain_mesh::GpuTerrain;
use crate::upload::{GpuModel, GpuPrimitive, LEVELS};

/// What the passes draw, all prepared for this frame: the instance lists
/// and blend order culled and sorted, the uniform block, palettes and
/// lines uploaded.
pub(crate) struct Passes<'a> {
    pub frame: &'a FrameData<'a>,
    pub models: &'a [GpuModel],
    pub instances: &'a InstanceBuffers,
    pub blend_order: &'a BlendOrder,
    pub pipelines: &'a Pipelines,
    pub globals: &'a Globals,
    pub targets: &'a Targets,
    /// The height field drawn instead of the flat ground.
    pub terrain: Option<&'a GpuTerrain>,
    /// The debug lines' vertices: depth-tested, then overlay.
    pub lines: &'a wgpu::Buffer,
    /// The part of the target that is seen and the colour the rest is
    /// cleared to (see `Renderer::set_visible_rect`).
    pub visible: Option<([u32; 4], wgpu::Color)>,
    pub sky: SkyStyle,
}

/// Draws primitive `p` for the instances listed from `first` on, `counts`
/// at each level of detail in turn, one call for each run of levels that
/// resolve to the same mesh; returns the calls.
/// `materials`: the primitive's material and its baked variant, bound per
/// level where its coarse level is baked (`None`: leave the binding).
fn draw_levels(
    pass: &mut wgpu::RenderPass<'_>,
    p: &GpuPrimitive,
    materials: Option<(&wgpu::BindGroup, &wgpu::BindGroup)>,
    first: u32,
    counts: &[u32; LEVELS],
) -> u32 {
    let mut calls = 0;
    let mut start = first;
    let mut level = 0;
    while level < LEVELS {
        let mesh = p.resolve(level);
        let mut end = start + counts[level];
        level += 1;
        while level < LEVELS && p.resolve(level) == mesh {
            end += counts[level];
            level += 1;
        }
        if end > start {
            let (vertices, indices, index_count) = p.mesh(mesh);
            if let Some((full, baked)) = materials {
                pass.set_bind_group(2, if mesh == 2 && p.baked_lod { baked } else { full }, &[]);
            }
            pass.set_vertex_buffer(0, vertices.slice(..));
            pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..index_count, 0, start..end);
            calls += 1;
        }
        start = end;
    }
    calls
}

impl Passes<'_> {
    /// The visible rectangle as a scissor on a `width`×`height` attachment.
    fn scissor(&self, width: u32, height: u32) -> Option<[u32; 4]> {
        self.targets.scissor(self.visible.map(|(rect, _)| rect), width, height)
    }

    /// Shadow map `layer` (0: the focus's, 1: the crowd's); returns the
    /// mesh draw calls recorded.
    pub fn shadow(&self, encoder: &mut wgpu::CommandEncoder, layer: usize) -> u32 {
        let frame = self.frame;
        let globals = if layer == 0 { &self.globals.bind_group } else { &self.globals.crowd_bind_group };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(if layer == 0 { "shadow" } else { "crowd shadow" }),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.globals.shadow_layers[layer],
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let mut calls = 0;
        // Opaque casters first, then those with an alpha cutout.
        for masked in [false, true] {
            let pipeline = if masked { self.pipelines.shadow_masked.as_ref() } else { Some(&self.pipelines.shadow) };
            let Some(pipeline) = pipeline else { continue };
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, globals, &[]);
            pass.set_bind_group(1, &self.instances.palette_bind_group, &[]);
            pass.set_vertex_buffer(1, self.instances.list.slice(..));
            for (draw, lists) in frame.models.iter().zip(&self.instances.draws) {
                let Some(m) = self.models.get(draw.model.0) else { continue };
                for p in m.primitives.iter().filter(|p| casts_masked(p.kind) == masked) {
                    // Masked primitives read their texture's alpha (never baked).
                    let materials = masked.then(|| (&m.materials[p.material], &m.baked_materials[p.material]));
                    calls += draw_levels(&mut pass, p, materials, lists.shadow[layer], &lists.shadow_levels[layer]);
                }
            }
        }
        calls
    }

    /// The scene into `target` (the caller's view, or the scaled scene's);
    /// returns the mesh draw calls recorded.
    pub fn scene(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) -> u32 {
        let (width, height) = (self.targets.scene_width, self.targets.scene_height);
        let (view, resolve_target) = match &self.targets.msaa_color {
            Some(msaa) => (msaa, Some(target)),
            None => (target, None),
        };
        // A flat sky is the clear colour itself, unless the clear colour is
        // the one outside the visible rectangle.
        let clear = match (self.visible, self.sky) {
            (Some((_, outside)), _) => outside,
            (None, SkyStyle::Flat) => {
                let c = self.frame.lighting.horizon_color;
                wgpu::Color { r: c.x as f64, g: c.y as f64, b: c.z as f64, a: 1.0 }
            }
            (None, SkyStyle::Gradient) => wgpu::Color::BLACK,
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    // The multisampled image is only needed until it is resolved.
                    store: if resolve_target.is_some() { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.targets.depth,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_viewport(0.0, 0.0, width as f32, height as f32, 0.0, 1.0);
        if let Some([x, y, w, h]) = self.scissor(width, height) {
            pass.set_scissor_rect(x, y, w, h);
        }
        // Near to far: the characters, the ground, then the sky only where
        // nothing else is (the depth test spares hidden pixels their shading).
        let mut calls = self.opaque_meshes(&mut pass);
        self.ground(&mut pass);
        self.sky(&mut pass);
        calls += self.blended_meshes(&mut pass);
        self.lines(&mut pass);
        calls
    }

    /// The opaque and masked meshes, kind by kind, each draw's visible
    /// instances near to far: at full detail, then those small enough for
    /// the reduced level; returns the draw calls.
    fn opaque_meshes(&self, pass: &mut wgpu::RenderPass<'_>) -> u32 {
        let frame = self.frame;
        let mut calls = 0;
        for kind in OPAQUE_KINDS {
            let Some(pipeline) = &self.pipelines.mesh[kind.index()] else { continue };
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &self.globals.lit_bind_group, &[]);
            pass.set_bind_group(1, &self.instances.palette_bind_group, &[]);
            pass.set_vertex_buffer(1, self.instances.list.slice(..));
            for (draw, lists) in frame.models.iter().zip(&self.instances.draws) {
                let Some(m) = self.models.get(draw.model.0).filter(|_| lists.visible_count > 0) else { continue };
                for p in m.primitives.iter().filter(|p| p.kind == kind) {
                    let materials = (&m.materials[p.material], &m.baked_materials[p.material]);
                    calls += draw_levels(pass, p, Some(materials), lists.visible, &lists.levels);
                }
            }
        }
        calls
    }

    /// The height field, or the flat grid (if the frame shows the ground).
    fn ground(&self, pass: &mut wgpu::RenderPass<'_>) {
        match (self.terrain, self.frame.ground) {
            (Some(t), true) => {
                pass.set_pipeline(&self.pipelines.terrain);
                pass.set_bind_group(0, &self.globals.lit_bind_group, &[]);
                pass.set_vertex_buffer(0, t.vertices.slice(..));
                pass.set_index_buffer(t.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..t.index_count, 0, 0..1);
            }
            (None, true) => {
                pass.set_pipeline(&self.pipelines.ground);
                pass.set_bind_group(0, &self.globals.lit_bind_group, &[]);
                pass.draw(0..6, 0..1);
            }
            (_, false) => {}
        }
    }

    /// The sky where nothing else was drawn (a flat sky is the clear
    /// colour, unless that is the one outside the visible rectangle).
    fn sky(&self, pass: &mut wgpu::RenderPass<'_>) {
        let flat_sky = if self.visible.is_some() { self.pipelines.flat_sky.as_ref() } else { None };
        if let Some(sky) = self.pipelines.sky.as_ref().or(flat_sky) {
            pass.set_pipeline(sky);
            pass.set_bind_group(0, &self.globals.bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }

    /// The blended primitives in the frame's blend order, each for all of
    /// its draw's visible instances back to front; returns the draw calls.
    fn blended_meshes(&self, pass: &mut wgpu::RenderPass<'_>) -> u32 {
        let frame = self.frame;
        let mut calls = 0;
        let mut current: Option<usize> = None;
        for &(_, d, i) in self.blend_order.entries() {
            let (draw, lists) = (&frame.models[d as usize], &self.instances.draws[d as usize]);
            let m = &self.models[draw.model.0];
            let p = &m.primitives[i as usize];
            let Some(pipeline) = &self.pipelines.mesh[p.kind.index()] else { continue };
            if current != Some(p.kind.index()) {
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &self.globals.lit_bind_group, &[]);
                pass.set_bind_group(1, &self.instances.palette_bind_group, &[]);
                pass.set_vertex_buffer(1, self.instances.list.slice(..));
                current = Some(p.kind.index());
            }
            pass.set_bind_group(2, &m.materials[p.material], &[]);
            pass.set_vertex_buffer(0, p.vertices.slice(..));
            pass.set_index_buffer(p.indices.slice(..), wgpu::IndexFormat::Uint32);
            let first = lists.back_to_front;
            pass.draw_indexed(0..p.index_count, 0, first..first + lists.visible_count);
            calls += 1;
        }
        calls
    }

    /// The debug lines: depth-tested, then the overlay on top.
    fn lines(&self, pass: &mut wgpu::RenderPass<'_>) {
        let frame = self.frame;
        let line_count = (frame.lines.depth_tested.len() + frame.lines.overlay.len()) as u32;
        if line_count > 0 {
            let split = frame.lines.depth_tested.len() as u32;
            pass.set_vertex_buffer(0, self.lines.slice(..));
            pass.set_bind_group(0, &self.globals.bind_group, &[]);
            if split > 0 {
                pass.set_pipeline(&self.pipelines.lines);
                pass.draw(0..split, 0..1);
            }
            if line_count > split {
                pass.set_pipeline(&self.pipelines.overlay);
                pass.draw(split..line_count, 0..1);
            }
        }
    }

    /// With a render scale below 1: the scaled scene onto the whole of
    /// `target`.
    pub fn upscale(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        if let Some((_, upscale)) = &self.targets.scaled {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("upscale"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(self.visible.map_or(wgpu::Color::BLACK, |(_, c)| c)),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if let Some([x, y, w, h]) = self.scissor(self.targets.width, self.targets.height) {
                pass.set_scissor_rect(x, y, w, h);
            }
            pass.set_pipeline(&self.pipelines.upscale);
            pass.set_bind_group(0, upscale, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}
