//! The per-frame uniform block every shader reads (`shaders/common.wgsl`),
//! the two shadow maps it is rendered with, and the sun's views that make
//! those maps.

use glam::{Mat4, Vec3};

use crate::frame::FrameData;
use crate::layouts::Layouts;
use crate::targets::DEPTH_FORMAT;

/// The uniform block of `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GlobalsUniform {
    view_proj: [[f32; 4]; 4],
    inv_view_proj: [[f32; 4]; 4],
    light_view_proj: [[f32; 4]; 4],
    crowd_light_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
    light_color: [f32; 4],
    sky_color: [f32; 4],
    horizon_color: [f32; 4],
    ground_color: [f32; 4],
    params: [f32; 4],
}

/// The per-frame uniform block, the shadow maps it is rendered with, and the
/// bind groups over both. Two maps (layers of one texture): the focus's,
/// as sharp as one character needs, and, only when the reach takes in more
/// of the crowd, the crowd's around it.
pub(crate) struct Globals {
    buffer: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
    /// With both shadow maps and their comparison sampler.
    pub lit_bind_group: wgpu::BindGroup,
    /// The uniform block again with the crowd's light matrix as the light's,
    /// for rendering the crowd's shadow map with the same shader.
    crowd_buffer: wgpu::Buffer,
    pub crowd_bind_group: wgpu::BindGroup,
    /// Each layer as a render target: the focus's, the crowd's.
    pub shadow_layers: [wgpu::TextureView; 2],
    pub shadow_size: u32,
}

impl Globals {
    /// With a `shadow_size`² shadow map (1 texel when shadows are off, so
    /// the bind groups stay the same).
    pub fn new(device: &wgpu::Device, layouts: &Layouts, shadow_size: u32) -> Globals {
        let shadow_size = shadow_size.max(1);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: size_of::<GlobalsUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let crowd_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals (crowd shadow)"),
            size: size_of::<GlobalsUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shadow_texture = crate::gpu::texture_2d(
            device,
            "shadow maps",
            wgpu::Extent3d { width: shadow_size, height: shadow_size, depth_or_array_layers: 2 },
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let shadow_view = shadow_texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let shadow_layers = [0, 1].map(|layer| {
            shadow_texture.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2),
                base_array_layer: layer,
                array_layer_count: Some(1),
                ..Default::default()
            })
        });
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &layouts.globals,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() }],
        });
        let lit_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals + shadow map"),
            layout: &layouts.lit_globals,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&shadow_view) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&shadow_sampler) },
            ],
        });
        let crowd_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals (crowd shadow)"),
            layout: &layouts.globals,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: crowd_buffer.as_entire_binding() }],
        });
        Globals { buffer, bind_group, lit_bind_group, crowd_buffer, crowd_bind_group, shadow_layers, shadow_size }
    }
}

impl Globals {
    /// Writes this frame's uniform block (and the crowd's copy when its
    /// shadow map is drawn).
    pub fn write(&self, queue: &wgpu::Queue, frame: &FrameData, view_proj: Mat4, lights: &LightViews) {
        let lit = &frame.lighting;
        let globals = GlobalsUniform {
            view_proj: view_proj.to_cols_array_2d(),
            inv_view_proj: view_proj.inverse().to_cols_array_2d(),
            light_view_proj: lights.focus.to_cols_array_2d(),
            crowd_light_view_proj: lights.crowd.to_cols_array_2d(),
            eye: frame.camera.eye.extend(1.0).to_array(),
            // w: whether the crowd's shadow map is drawn.
            light_dir: lights.to_light.extend(if lights.crowd_shadow { 1.0 } else { 0.0 }).to_array(),
            light_color: lit.light_color.extend(1.0).to_array(),
            sky_color: lit.sky_color.extend(1.0).to_array(),
            horizon_color: lit.horizon_color.extend(1.0).to_array(),
            ground_color: lit.ground_color.extend(1.0).to_array(),
            params: [lit.grid_fade_m, 1.0 / self.shadow_size as f32, lit.ambient, lit.fog_m],
        };
        queue.write_buffer(&self.buffer, 0, bytemuck::bytes_of(&globals));
        if lights.crowd_shadow {
            let crowd = GlobalsUniform { light_view_proj: globals.crowd_light_view_proj, ..globals };
            queue.write_buffer(&self.crowd_buffer, 0, bytemuck::bytes_of(&crowd));
        }
    }
}

/// The sun's view-projections of the frame's two shadow maps: the
/// focus's covers its sphere; the crowd's, only when the shadow reach
/// takes in visible instances beyond it, the sphere with the same centre
/// grown to them.
pub(crate) struct LightViews {
    /// Unit vector from the scene towards the sun.
    pub to_light: Vec3,
    pub focus: Mat4,
    /// The focus's again when the crowd's map is not drawn.
    pub crowd: Mat4,
    /// Whether the crowd's shadow map is drawn.
    pub crowd_shadow: bool,
}

impl LightViews {
    /// `reach_radius_m`: the radius about the focus's centre that takes in
    /// the visible instances within the frame's shadow reach (culling's
    /// [`FrameStats::shadow_radius_m`](crate::FrameStats::shadow_radius_m)).
    pub fn new(frame: &FrameData, reach_radius_m: f32) -> LightViews {
        let l = frame.lighting.to_light.normalize_or(Vec3::Y);
        let center = frame.shadow_focus.0;
        let light = |radius: f32| {
            let up = if l.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
            let view = glam::camera::rh::view::look_at_mat4(center + l * radius * 2.0, center, up);
            let proj =
                glam::camera::rh::proj::directx::orthographic(-radius, radius, -radius, radius, 0.0, radius * 4.0);
            proj * view
        };
        let focus = light(frame.shadow_focus.1);
        let crowd_shadow = reach_radius_m > frame.shadow_focus.1 * 1.05;
        let crowd = if crowd_shadow { light(reach_radius_m) } else { focus };
        LightViews { to_light: l, focus, crowd, crowd_shadow }
    }
}
