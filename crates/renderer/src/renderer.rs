//! The scene renderer: pipelines and targets are built once; `render`
//! records one frame (shadow pass, then sky, ground, characters and debug
//! lines in one MSAA pass resolved into the caller's target view).

use std::borrow::Cow;

use glam::{Mat4, Vec3, Vec4};
use wgpu::util::DeviceExt;

use crate::camera::CameraMatrices;
use crate::lines::{DebugLines, LineVertex};
use crate::model::{Model, Vertex};
use crate::terrain_mesh::{GpuTerrain, HeightField, MAX_TERRAIN_VERTICES, TerrainMesh, terrain_vertex_layout};

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const SHADOW_MAP_SIZE: u32 = 2048;

/// The uniform block of `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GlobalsUniform {
    view_proj: [[f32; 4]; 4],
    inv_view_proj: [[f32; 4]; 4],
    light_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
    light_color: [f32; 4],
    sky_color: [f32; 4],
    horizon_color: [f32; 4],
    ground_color: [f32; 4],
    params: [f32; 4],
}

/// Sun, sky and ground (linear RGB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Unit vector from the scene towards the sun.
    pub to_light: Vec3,
    pub light_color: Vec3,
    pub sky_color: Vec3,
    pub horizon_color: Vec3,
    pub ground_color: Vec3,
    pub ambient: f32,
    /// Distance at which the grid has faded out (m).
    pub grid_fade_m: f32,
    /// Distance over which the scene fades into the horizon colour (m).
    pub fog_m: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            to_light: Vec3::new(0.45, 0.8, 0.35).normalize(),
            light_color: Vec3::new(1.7, 1.6, 1.45),
            sky_color: Vec3::new(0.30, 0.45, 0.75),
            horizon_color: Vec3::new(0.72, 0.78, 0.86),
            ground_color: Vec3::new(0.33, 0.32, 0.30),
            ambient: 0.55,
            grid_fade_m: 12.0,
            fog_m: 40.0,
        }
    }
}

/// A model uploaded with [`Renderer::add_model`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelId(usize);

/// One model to draw this frame with its matrix palette (see
/// [`Model::palette_from_world`]). A model is drawn at most once per frame.
#[derive(Clone, Copy, Debug)]
pub struct ModelDraw<'a> {
    pub model: ModelId,
    pub palette: &'a [Mat4],
}

/// Everything one frame shows.
#[derive(Clone, Copy, Debug)]
pub struct FrameData<'a> {
    pub camera: CameraMatrices,
    pub lighting: Lighting,
    pub models: &'a [ModelDraw<'a>],
    pub lines: &'a DebugLines,
    /// Sphere (centre, radius in m) the shadow map covers: the character.
    pub shadow_focus: (Vec3, f32),
    pub ground: bool,
}

struct GpuPrimitive {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    material: usize,
}

struct GpuModel {
    primitives: Vec<GpuPrimitive>,
    materials: Vec<wgpu::BindGroup>,
    palette: wgpu::Buffer,
    palette_len: usize,
    palette_bind_group: wgpu::BindGroup,
}

struct Targets {
    width: u32,
    height: u32,
    msaa_color: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
}

/// Owns every pipeline and GPU resource; draws into any view of `color_format`.
/// Owns every pipeline and GPU resource; draws into any view of `color_format`.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    color_format: wgpu::TextureFormat,
    sample_count: u32,
    layouts: Layouts,
    globals: Globals,
    material_sampler: wgpu::Sampler,
    white: wgpu::TextureView,
    pipelines: Pipelines,
    line_buffer: wgpu::Buffer,
    line_capacity: usize,
    models: Vec<GpuModel>,
    targets: Targets,
    /// The height field drawn instead of the flat ground (`set_ground`).
    terrain: Option<GpuTerrain>,
}

fn shader(device: &wgpu::Device, label: &str, parts: &[&str]) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(parts.concat())),
    })
}

const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");
const LIGHTING_WGSL: &str = include_str!("../../../shaders/lighting.wgsl");
const SKINNING_WGSL: &str = include_str!("../../../shaders/skinning.wgsl");
const MESH_WGSL: &str = include_str!("../../../shaders/mesh.wgsl");
const SHADOW_WGSL: &str = include_str!("../../../shaders/shadow.wgsl");
const GROUND_WGSL: &str = include_str!("../../../shaders/ground.wgsl");
const SKY_WGSL: &str = include_str!("../../../shaders/sky.wgsl");
const LINES_WGSL: &str = include_str!("../../../shaders/lines.wgsl");
const TERRAIN_WGSL: &str = include_str!("../../../shaders/terrain.wgsl");

const VERTEX_ATTRIBUTES: [wgpu::VertexAttribute; 6] = wgpu::vertex_attr_array![
    0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Uint32x4, 5 => Float32x4
];
const LINE_ATTRIBUTES: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];

fn vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &VERTEX_ATTRIBUTES,
    }
}

fn line_vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: size_of::<LineVertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &LINE_ATTRIBUTES,
    }
}

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn texture_entry(binding: u32, sample_type: wgpu::TextureSampleType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

fn sampler_entry(binding: u32, ty: wgpu::SamplerBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Sampler(ty),
        count: None,
    }
}

/// The bind group layouts, by group: 0 is `globals` (or `lit_globals`,
/// which adds the shadow map), 1 a model's matrix `palette`, 2 a `material`.
struct Layouts {
    globals: wgpu::BindGroupLayout,
    lit_globals: wgpu::BindGroupLayout,
    palette: wgpu::BindGroupLayout,
    material: wgpu::BindGroupLayout,
}

impl Layouts {
    fn new(device: &wgpu::Device) -> Layouts {
        let layout = |label: &str, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        Layouts {
            globals: layout("globals", &[uniform_entry(0)]),
            lit_globals: layout(
                "globals + shadow map",
                &[
                    uniform_entry(0),
                    texture_entry(1, wgpu::TextureSampleType::Depth),
                    sampler_entry(2, wgpu::SamplerBindingType::Comparison),
                ],
            ),
            palette: layout(
                "palette",
                &[wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                }],
            ),
            material: layout(
                "material",
                &[
                    uniform_entry(0),
                    texture_entry(1, wgpu::TextureSampleType::Float { filterable: true }),
                    sampler_entry(2, wgpu::SamplerBindingType::Filtering),
                ],
            ),
        }
    }

    fn pipeline_layout(device: &wgpu::Device, label: &str, groups: &[&wgpu::BindGroupLayout]) -> wgpu::PipelineLayout {
        let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
        device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &groups,
            immediate_size: 0,
        })
    }
}

/// The per-frame uniform block, the shadow map it is rendered with, and the
/// bind groups over both.
struct Globals {
    buffer: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// With the shadow map and its comparison sampler.
    lit_bind_group: wgpu::BindGroup,
    shadow_view: wgpu::TextureView,
}

impl Globals {
    fn new(device: &wgpu::Device, layouts: &Layouts) -> Globals {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: size_of::<GlobalsUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shadow_texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow map"),
            size: wgpu::Extent3d { width: SHADOW_MAP_SIZE, height: SHADOW_MAP_SIZE, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let shadow_view = shadow_texture.create_view(&wgpu::TextureViewDescriptor::default());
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
        Globals { buffer, bind_group, lit_bind_group, shadow_view }
    }
}

/// What every pipeline of the scene pass shares: its colour target
/// (alpha-blended), multisampling and depth format. Each pipeline is one
/// shader module with `vs_main` and `fs_main`.
struct ScenePass {
    color_targets: [Option<wgpu::ColorTargetState>; 1],
    multisample: wgpu::MultisampleState,
}

impl ScenePass {
    fn new(color_format: wgpu::TextureFormat, sample_count: u32) -> ScenePass {
        ScenePass {
            color_targets: [Some(wgpu::ColorTargetState {
                format: color_format,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
            multisample: wgpu::MultisampleState { count: sample_count, mask: !0, alpha_to_coverage_enabled: false },
        }
    }

    fn depth(write: bool, compare: wgpu::CompareFunction) -> Option<wgpu::DepthStencilState> {
        Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn pipeline(
        &self,
        device: &wgpu::Device,
        label: &str,
        layout: &wgpu::PipelineLayout,
        module: &wgpu::ShaderModule,
        buffers: &[Option<wgpu::VertexBufferLayout>],
        topology: wgpu::PrimitiveTopology,
        depth_stencil: Option<wgpu::DepthStencilState>,
    ) -> wgpu::RenderPipeline {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers,
            },
            primitive: wgpu::PrimitiveState { topology, ..Default::default() },
            depth_stencil,
            multisample: self.multisample,
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &self.color_targets,
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    /// Skinned, lit, shadowed meshes (`mesh.wgsl`): groups lit globals,
    /// palette, material.
    fn mesh(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout =
            Layouts::pipeline_layout(device, "mesh", &[&layouts.lit_globals, &layouts.palette, &layouts.material]);
        let module = shader(device, "mesh.wgsl", &[COMMON_WGSL, LIGHTING_WGSL, SKINNING_WGSL, MESH_WGSL]);
        let depth = Self::depth(true, wgpu::CompareFunction::Less);
        self.pipeline(
            device,
            "mesh",
            &layout,
            &module,
            &[Some(vertex_layout())],
            wgpu::PrimitiveTopology::TriangleList,
            depth,
        )
    }

    /// The grid on y = 0, receiving the shadow (`ground.wgsl`).
    fn ground(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "ground", &[&layouts.lit_globals]);
        let module = shader(device, "ground.wgsl", &[COMMON_WGSL, LIGHTING_WGSL, GROUND_WGSL]);
        let depth = Self::depth(true, wgpu::CompareFunction::Less);
        self.pipeline(device, "ground", &layout, &module, &[], wgpu::PrimitiveTopology::TriangleList, depth)
    }

    /// A height field's mesh, receiving the shadow (`terrain.wgsl`).
    fn terrain(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "terrain", &[&layouts.lit_globals]);
        let module = shader(device, "terrain.wgsl", &[COMMON_WGSL, LIGHTING_WGSL, TERRAIN_WGSL]);
        let depth = Self::depth(true, wgpu::CompareFunction::Less);
        let buffers = [Some(terrain_vertex_layout())];
        self.pipeline(device, "terrain", &layout, &module, &buffers, wgpu::PrimitiveTopology::TriangleList, depth)
    }

    /// The sky gradient behind everything (`sky.wgsl`), no depth write.
    fn sky(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "sky", &[&layouts.globals]);
        let module = shader(device, "sky.wgsl", &[COMMON_WGSL, SKY_WGSL]);
        let depth = Self::depth(false, wgpu::CompareFunction::Always);
        self.pipeline(device, "sky", &layout, &module, &[], wgpu::PrimitiveTopology::TriangleList, depth)
    }

    /// Debug lines (`lines.wgsl`): depth-tested, and an overlay drawn on top.
    fn lines(&self, device: &wgpu::Device, layouts: &Layouts) -> (wgpu::RenderPipeline, wgpu::RenderPipeline) {
        let layout = Layouts::pipeline_layout(device, "lines", &[&layouts.globals]);
        let module = shader(device, "lines.wgsl", &[COMMON_WGSL, LINES_WGSL]);
        let buffers = [Some(line_vertex_layout())];
        let lines = wgpu::PrimitiveTopology::LineList;
        let tested = Self::depth(false, wgpu::CompareFunction::LessEqual);
        let overlay = Self::depth(false, wgpu::CompareFunction::Always);
        (
            self.pipeline(device, "lines", &layout, &module, &buffers, lines, tested),
            self.pipeline(device, "overlay lines", &layout, &module, &buffers, lines, overlay),
        )
    }
}

/// The shadow map's depth-only pipeline (`shadow.wgsl`, the mesh shader's
/// skinning): groups globals, palette.
fn shadow_pipeline(device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
    let layout = Layouts::pipeline_layout(device, "shadow", &[&layouts.globals, &layouts.palette]);
    let module = shader(device, "shadow.wgsl", &[COMMON_WGSL, SKINNING_WGSL, SHADOW_WGSL]);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("shadow"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(vertex_layout())],
        },
        primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            // Slope-scaled bias against shadow acne on the lit side.
            bias: wgpu::DepthBiasState { constant: 2, slope_scale: 2.0, clamp: 0.0 },
        }),
        multisample: wgpu::MultisampleState::default(),
        fragment: None,
        multiview_mask: None,
        cache: None,
    })
}

/// Every pipeline, in the order a frame uses them.
struct Pipelines {
    shadow: wgpu::RenderPipeline,
    sky: wgpu::RenderPipeline,
    ground: wgpu::RenderPipeline,
    mesh: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    overlay: wgpu::RenderPipeline,
    terrain: wgpu::RenderPipeline,
}

impl Pipelines {
    fn new(
        device: &wgpu::Device,
        layouts: &Layouts,
        color_format: wgpu::TextureFormat,
        sample_count: u32,
    ) -> Pipelines {
        let scene = ScenePass::new(color_format, sample_count);
        let (lines, overlay) = scene.lines(device, layouts);
        Pipelines {
            shadow: shadow_pipeline(device, layouts),
            sky: scene.sky(device, layouts),
            ground: scene.ground(device, layouts),
            mesh: scene.mesh(device, layouts),
            lines,
            overlay,
            terrain: scene.terrain(device, layouts),
        }
    }
}

/// 4× MSAA where the format can be multisampled and resolved, else 1×.
fn sample_count(adapter: &wgpu::Adapter, color_format: wgpu::TextureFormat) -> u32 {
    let flags = adapter.get_texture_format_features(color_format).flags;
    if flags.sample_count_supported(4) && flags.contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE) {
        4
    } else {
        1
    }
}

impl Renderer {
    /// Builds pipelines for targets of `color_format` and size `width`×`height`
    /// with 4× MSAA (1× if the format cannot be multisampled).
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        adapter: &wgpu::Adapter,
        color_format: wgpu::TextureFormat,
        width: u32,
        height: u32,
    ) -> Renderer {
        let sample_count = sample_count(adapter, color_format);
        let layouts = Layouts::new(device);
        let globals = Globals::new(device, &layouts);
        let pipelines = Pipelines::new(device, &layouts, color_format, sample_count);
        let material_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("material"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let white = upload_texture(device, queue, 1, 1, &[255, 255, 255, 255], "white");
        let line_capacity = 4096;
        let line_buffer = line_buffer(device, line_capacity);
        let targets = create_targets(device, color_format, sample_count, width, height);
        tracing::debug!(?color_format, sample_count, width, height, "renderer ready");
        Renderer {
            device: device.clone(),
            queue: queue.clone(),
            color_format,
            sample_count,
            layouts,
            globals,
            material_sampler,
            white,
            pipelines,
            line_buffer,
            line_capacity,
            models: Vec::new(),
            targets,
            terrain: None,
        }
    }

    pub fn color_format(&self) -> wgpu::TextureFormat {
        self.color_format
    }

    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    pub fn size(&self) -> (u32, u32) {
        (self.targets.width, self.targets.height)
    }

    /// Recreates the depth and MSAA targets for a new target size.
    pub fn resize(&mut self, width: u32, height: u32) {
        let (width, height) = (width.max(1), height.max(1));
        if (width, height) != self.size() {
            self.targets = create_targets(&self.device, self.color_format, self.sample_count, width, height);
        }
    }

    /// The ground: `Some` draws `field` (its mesh built and uploaded once,
    /// here, decimated to at most [`MAX_TERRAIN_VERTICES`]), `None` the flat
    /// grid on y = 0. An invalid field is an error and changes nothing.
    pub fn set_ground(&mut self, field: Option<HeightField>) -> Result<(), crate::RenderError> {
        self.terrain = match field {
            Some(f) => {
                let mesh = TerrainMesh::build(&f, MAX_TERRAIN_VERTICES).map_err(crate::RenderError::Ground)?;
                tracing::debug!(vertices = mesh.vertices.len(), stride = mesh.stride, "terrain mesh");
                Some(GpuTerrain::new(&self.device, &mesh))
            }
            None => None,
        };
        Ok(())
    }

    /// Uploads a model's meshes, materials and textures.
    pub fn add_model(&mut self, model: &Model) -> ModelId {
        let device = &self.device;
        let textures: Vec<wgpu::TextureView> = model
            .textures
            .iter()
            .enumerate()
            .map(|(i, t)| upload_texture(device, &self.queue, t.width, t.height, &t.rgba, &format!("texture {i}")))
            .collect();
        let mut materials: Vec<wgpu::BindGroup> = Vec::new();
        let mut material_bind_group = |base_color: Vec4, texture: &wgpu::TextureView| {
            let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("material"),
                contents: bytemuck::cast_slice(&base_color.to_array()),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            materials.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("material"),
                layout: &self.layouts.material,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(texture) },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(&self.material_sampler),
                    },
                ],
            }));
        };
        for m in &model.materials {
            let tex = m.base_color_texture.map_or(&self.white, |t| &textures[t]);
            material_bind_group(m.base_color, tex);
        }
        // The glTF default material: white, untextured.
        let default_material = model.materials.len();
        material_bind_group(Vec4::ONE, &self.white);

        let primitives = model
            .primitives
            .iter()
            .map(|p| GpuPrimitive {
                vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("vertices"),
                    contents: bytemuck::cast_slice(&p.vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("indices"),
                    contents: bytemuck::cast_slice(&p.indices),
                    usage: wgpu::BufferUsages::INDEX,
                }),
                index_count: p.indices.len() as u32,
                material: p.material.unwrap_or(default_material),
            })
            .collect();
        let palette_len = model.palette.len().max(1);
        let palette = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("palette"),
            size: (palette_len * size_of::<Mat4>()) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let palette_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("palette"),
            layout: &self.layouts.palette,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: palette.as_entire_binding() }],
        });
        self.models.push(GpuModel { primitives, materials, palette, palette_len, palette_bind_group });
        ModelId(self.models.len() - 1)
    }

    /// Records one frame into `encoder`, drawing into `target` (a view of a
    /// texture of this renderer's colour format and size).
    pub fn render(&mut self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView, frame: &FrameData) {
        let (width, height) = self.size();
        let view_proj = frame.camera.proj * frame.camera.view;
        let (center, radius) = frame.shadow_focus;
        let l = frame.lighting.to_light.normalize_or(Vec3::Y);
        let up = if l.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
        let light_view = glam::camera::rh::view::look_at_mat4(center + l * radius * 2.0, center, up);
        let light_proj =
            glam::camera::rh::proj::directx::orthographic(-radius, radius, -radius, radius, 0.0, radius * 4.0);
        let lit = &frame.lighting;
        let globals = GlobalsUniform {
            view_proj: view_proj.to_cols_array_2d(),
            inv_view_proj: view_proj.inverse().to_cols_array_2d(),
            light_view_proj: (light_proj * light_view).to_cols_array_2d(),
            eye: frame.camera.eye.extend(1.0).to_array(),
            light_dir: l.extend(0.0).to_array(),
            light_color: lit.light_color.extend(1.0).to_array(),
            sky_color: lit.sky_color.extend(1.0).to_array(),
            horizon_color: lit.horizon_color.extend(1.0).to_array(),
            ground_color: lit.ground_color.extend(1.0).to_array(),
            params: [lit.grid_fade_m, 1.0 / SHADOW_MAP_SIZE as f32, lit.ambient, lit.fog_m],
        };
        self.queue.write_buffer(&self.globals.buffer, 0, bytemuck::bytes_of(&globals));
        for draw in frame.models {
            let m = &self.models[draw.model.0];
            let n = draw.palette.len().min(m.palette_len);
            self.queue.write_buffer(&m.palette, 0, bytemuck::cast_slice(&draw.palette[..n]));
        }
        let line_count = frame.lines.depth_tested.len() + frame.lines.overlay.len();
        if line_count > self.line_capacity {
            self.line_capacity = line_count.next_power_of_two();
            self.line_buffer = line_buffer(&self.device, self.line_capacity);
        }
        // Depth-tested lines first, the overlay right after them.
        let (tested, overlay) = (&frame.lines.depth_tested, &frame.lines.overlay);
        if !tested.is_empty() {
            self.queue.write_buffer(&self.line_buffer, 0, bytemuck::cast_slice(tested));
        }
        if !overlay.is_empty() {
            let offset = (tested.len() * size_of::<LineVertex>()) as u64;
            self.queue.write_buffer(&self.line_buffer, offset, bytemuck::cast_slice(overlay));
        }

        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("shadow"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.globals.shadow_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipelines.shadow);
            pass.set_bind_group(0, &self.globals.bind_group, &[]);
            for draw in frame.models {
                let m = &self.models[draw.model.0];
                pass.set_bind_group(1, &m.palette_bind_group, &[]);
                for p in &m.primitives {
                    pass.set_vertex_buffer(0, p.vertices.slice(..));
                    pass.set_index_buffer(p.indices.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(0..p.index_count, 0, 0..1);
                }
            }
        }

        let (view, resolve_target) = match &self.targets.msaa_color {
            Some(msaa) => (msaa, Some(target)),
            None => (target, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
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
        pass.set_pipeline(&self.pipelines.sky);
        pass.set_bind_group(0, &self.globals.bind_group, &[]);
        pass.draw(0..3, 0..1);
        match (&self.terrain, frame.ground) {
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
        pass.set_pipeline(&self.pipelines.mesh);
        pass.set_bind_group(0, &self.globals.lit_bind_group, &[]);
        for draw in frame.models {
            let m = &self.models[draw.model.0];
            pass.set_bind_group(1, &m.palette_bind_group, &[]);
            for p in &m.primitives {
                pass.set_bind_group(2, &m.materials[p.material], &[]);
                pass.set_vertex_buffer(0, p.vertices.slice(..));
                pass.set_index_buffer(p.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..p.index_count, 0, 0..1);
            }
        }
        if line_count > 0 {
            let split = frame.lines.depth_tested.len() as u32;
            pass.set_vertex_buffer(0, self.line_buffer.slice(..));
            pass.set_bind_group(0, &self.globals.bind_group, &[]);
            if split > 0 {
                pass.set_pipeline(&self.pipelines.lines);
                pass.draw(0..split, 0..1);
            }
            if line_count as u32 > split {
                pass.set_pipeline(&self.pipelines.overlay);
                pass.draw(split..line_count as u32, 0..1);
            }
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

fn create_targets(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
    samples: u32,
    width: u32,
    height: u32,
) -> Targets {
    let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
    let make = |label: &str, format: wgpu::TextureFormat| {
        device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&wgpu::TextureViewDescriptor::default())
    };
    Targets {
        width,
        height,
        msaa_color: (samples > 1).then(|| make("msaa colour", format)),
        depth: make("depth", DEPTH_FORMAT),
    }
}

fn upload_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    width: u32,
    height: u32,
    rgba: &[u8],
    label: &str,
) -> wgpu::TextureView {
    let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        // glTF base colour textures are sRGB-encoded.
        format: wgpu::TextureFormat::Rgba8UnormSrgb,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        rgba,
        wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(width * 4), rows_per_image: Some(height) },
        size,
    );
    texture.create_view(&wgpu::TextureViewDescriptor::default())
}
