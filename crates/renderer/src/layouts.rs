//! How buffers and bind groups look to the shaders: the vertex layouts
//! (mesh vertex, instance entry, line vertex) and the bind group layouts
//! every pipeline is built from.

use crate::lines::LineVertex;
use crate::model::Vertex;

const VERTEX_ATTRIBUTES: [wgpu::VertexAttribute; 7] = wgpu::vertex_attr_array![
    0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Uint32x4, 5 => Float32x4, 6 => Float32x4
];
const INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![7 => Uint32];
const LINE_ATTRIBUTES: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];

pub(crate) fn vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &VERTEX_ATTRIBUTES,
    }
}

/// Per instance: the first slot of its palette in the frame's palette buffer.
pub(crate) fn instance_layout() -> wgpu::VertexBufferLayout<'static> {
    wgpu::VertexBufferLayout {
        array_stride: size_of::<u32>() as u64,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &INSTANCE_ATTRIBUTES,
    }
}

pub(crate) fn line_vertex_layout() -> wgpu::VertexBufferLayout<'static> {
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

/// Where the frame's skinning palettes live for the vertex shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaletteStorage {
    /// A storage buffer (`shaders/palette_buffer.wgsl`): Vulkan, Metal,
    /// DX12, WebGPU, desktop GL.
    Buffer,
    /// An RGBA32 float texture read with `textureLoad`
    /// (`shaders/palette_texture.wgsl`): for adapters with no storage
    /// buffers in the vertex stage, as WebGL2.
    Texture,
}

/// Matrices a row of the palette texture holds (four texels each): a row
/// is 1 024 texels wide, within WebGL2's smallest texture limit (2 048).
pub(crate) const PALETTE_ROW_MATRICES: usize = 256;

impl PaletteStorage {
    /// What `device` supports: the buffer where the vertex stage has
    /// storage buffers, else the texture. `MANN_PALETTE=texture` (or
    /// `buffer`) overrides it, so the WebGL2 path can be seen natively.
    pub fn for_device(device: &wgpu::Device) -> PaletteStorage {
        match std::env::var("MANN_PALETTE").as_deref() {
            Ok("texture") => return PaletteStorage::Texture,
            Ok("buffer") => return PaletteStorage::Buffer,
            Ok(other) if !other.is_empty() => {
                tracing::warn!(value = other, "MANN_PALETTE is not texture or buffer; ignored")
            }
            _ => {}
        }
        if device.limits().max_storage_buffers_per_shader_stage == 0 {
            PaletteStorage::Texture
        } else {
            PaletteStorage::Buffer
        }
    }

    /// The most matrices the frame's palettes may hold on `device`.
    pub(crate) fn max_matrices(self, device: &wgpu::Device) -> usize {
        let limits = device.limits();
        match self {
            PaletteStorage::Buffer => (limits.max_storage_buffer_binding_size as usize / size_of::<glam::Mat4>())
                .min(limits.max_buffer_size as usize / size_of::<glam::Mat4>()),
            PaletteStorage::Texture => PALETTE_ROW_MATRICES * limits.max_texture_dimension_2d as usize,
        }
    }

    /// The WGSL that binds the palettes and defines `palette_matrix`.
    pub(crate) fn wgsl(self) -> String {
        match self {
            PaletteStorage::Buffer => include_str!("../../../shaders/palette_buffer.wgsl").to_owned(),
            PaletteStorage::Texture => format!(
                "const PALETTE_ROW_MATRICES: u32 = {PALETTE_ROW_MATRICES}u;\n{}",
                include_str!("../../../shaders/palette_texture.wgsl")
            ),
        }
    }

    fn layout_entry(self) -> wgpu::BindGroupLayoutEntry {
        let ty = match self {
            PaletteStorage::Buffer => wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            PaletteStorage::Texture => wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
        };
        wgpu::BindGroupLayoutEntry { binding: 0, visibility: wgpu::ShaderStages::VERTEX, ty, count: None }
    }
}

/// The bind group layouts, by group: 0 is `globals` (or `lit_globals`,
/// which adds the shadow map), 1 a model's matrix `palette`, 2 a `material`;
/// `upscale` is the scaled scene for the upscale pass.
pub(crate) struct Layouts {
    /// Where the palettes live (the `palette` layout and the skinning shader follow it).
    pub palette_storage: PaletteStorage,
    pub globals: wgpu::BindGroupLayout,
    pub lit_globals: wgpu::BindGroupLayout,
    pub palette: wgpu::BindGroupLayout,
    pub material: wgpu::BindGroupLayout,
    pub upscale: wgpu::BindGroupLayout,
}

impl Layouts {
    pub fn new(device: &wgpu::Device, palette: PaletteStorage) -> Layouts {
        let layout = |label: &str, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        let color = wgpu::TextureSampleType::Float { filterable: true };
        Layouts {
            palette_storage: palette,
            globals: layout("globals", &[uniform_entry(0)]),
            lit_globals: layout(
                "globals + shadow map",
                &[
                    uniform_entry(0),
                    wgpu::BindGroupLayoutEntry {
                        ty: wgpu::BindingType::Texture {
                            sample_type: wgpu::TextureSampleType::Depth,
                            view_dimension: wgpu::TextureViewDimension::D2Array,
                            multisampled: false,
                        },
                        ..texture_entry(1, wgpu::TextureSampleType::Depth)
                    },
                    sampler_entry(2, wgpu::SamplerBindingType::Comparison),
                ],
            ),
            palette: layout("palette", &[palette.layout_entry()]),
            material: layout(
                "material",
                &[
                    uniform_entry(0),
                    texture_entry(1, color),
                    sampler_entry(2, wgpu::SamplerBindingType::Filtering),
                    texture_entry(3, color),
                    texture_entry(4, color),
                ],
            ),
            upscale: layout(
                "upscale",
                &[texture_entry(0, color), sampler_entry(1, wgpu::SamplerBindingType::Filtering)],
            ),
        }
    }

    pub fn pipeline_layout(
        device: &wgpu::Device,
        label: &str,
        groups: &[&wgpu::BindGroupLayout],
    ) -> wgpu::PipelineLayout {
        let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
        device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &groups,
            immediate_size: 0,
        })
    }
}
