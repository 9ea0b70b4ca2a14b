//! A model's upload to the GPU, once, in `add_model`: its textures and
//! material bind groups, each primitive's vertex and index buffers, and the
//! reduced level of detail of the larger ones.

use glam::Vec3;
use wgpu::util::DeviceExt;

use crate::instances::slot_spheres;
use crate::layouts::Layouts;
use crate::mesh_kind::{Alpha, MeshKind};
use crate::model::{AlphaMode, Material, Model, Primitive, Vertex};

/// One primitive's buffers and how it is drawn.
pub(crate) struct GpuPrimitive {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
    pub material: usize,
    pub kind: MeshKind,
    /// Mean vertex position in bind space and the palette slot that carries
    /// it: where a blended primitive is for sorting back to front.
    pub centroid: Vec3,
    pub anchor: usize,
    /// The reduced level of detail (opaque and masked primitives large
    /// enough to gain): its indices, their count, and its own vertices,
    /// only those the simplified mesh uses (a software rasteriser shades
    /// every vertex of the buffer range a draw touches, so a reduced index
    /// list over the full vertex buffer saved little).
    pub lod: Option<Lod>,
    /// The coarse level (about a sixteenth of the triangles), for
    /// instances a triangle budget leaves no more for.
    pub coarse: Option<Lod>,
    /// The coarse level carries the base colour texture in its vertex
    /// colours: drawn with [`GpuModel::baked_materials`].
    pub baked_lod: bool,
}

/// A primitive's reduced level of detail.
pub(crate) struct Lod {
    pub indices: wgpu::Buffer,
    pub index_count: u32,
    pub vertices: wgpu::Buffer,
}

impl Lod {
    fn upload(device: &wgpu::Device, vertices: &[Vertex], indices: &[u32], what: &str) -> Lod {
        Lod {
            indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(&format!("indices ({what})")),
                contents: bytemuck::cast_slice(indices),
                usage: wgpu::BufferUsages::INDEX,
            }),
            index_count: indices.len() as u32,
            vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(&format!("vertices ({what})")),
                contents: bytemuck::cast_slice(vertices),
                usage: wgpu::BufferUsages::VERTEX,
            }),
        }
    }
}

/// A model on the GPU: what [`ModelId`](crate::ModelId) names.
pub(crate) struct GpuModel {
    pub primitives: Vec<GpuPrimitive>,
    pub materials: Vec<wgpu::BindGroup>,
    /// Per material, the same without its maps: what the coarse level of a
    /// textured opaque primitive is drawn with (its vertex colours carry
    /// the texture, see [`lod_mesh`]).
    pub baked_materials: Vec<wgpu::BindGroup>,
    pub palette_len: usize,
    /// Per palette slot, the bind-space sphere of the vertices it moves
    /// (for [`palette_sphere`](crate::instances::palette_sphere)).
    pub slot_spheres: Vec<Option<(Vec3, f32)>>,
    pub has_blend: bool,
}

/// Levels of detail: full, reduced, coarse.
pub(crate) const LEVELS: usize = 3;

impl GpuPrimitive {
    /// The level actually drawn for `level` (the next finer one where a
    /// primitive lacks it): 0 full, 1 reduced, 2 coarse.
    pub fn resolve(&self, level: usize) -> usize {
        match level {
            2 if self.coarse.is_some() => 2,
            1 | 2 if self.lod.is_some() => 1,
            _ => 0,
        }
    }

    /// Vertex buffer, index buffer and index count of resolved `level`.
    pub fn mesh(&self, level: usize) -> (&wgpu::Buffer, &wgpu::Buffer, u32) {
        let lod = match self.resolve(level) {
            2 => self.coarse.as_ref(),
            1 => self.lod.as_ref(),
            _ => None,
        };
        lod.map_or((&self.vertices, &self.indices, self.index_count), |l| (&l.vertices, &l.indices, l.index_count))
    }
}

impl GpuModel {
    /// Uploads a model's meshes, materials and textures.
    pub fn upload(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layouts: &Layouts,
        defaults: &MaterialDefaults,
        model: &Model,
    ) -> GpuModel {
        let materials = upload_materials(device, queue, layouts, defaults, model, false);
        let baked_materials = upload_materials(device, queue, layouts, defaults, model, true);
        let default_material = Material::default();
        let primitives: Vec<GpuPrimitive> =
            model.primitives.iter().map(|p| GpuPrimitive::upload(device, model, p, &default_material)).collect();
        let palette_len = model.palette.len().max(1);
        let slot_spheres = slot_spheres(palette_len, model.primitives.iter().map(|p| &p.vertices[..]));
        let has_blend = primitives.iter().any(|p| p.kind.alpha == Alpha::Blend);
        GpuModel { primitives, materials, baked_materials, palette_len, slot_spheres, has_blend }
    }

    /// Primitives drawn blended (sorted back to front each frame).
    pub fn blended_primitives(&self) -> usize {
        self.primitives.iter().filter(|p| p.kind.alpha == Alpha::Blend).count()
    }

    /// Triangles at full and at reduced detail (primitives without a
    /// reduced level count the same in both).
    pub fn triangle_counts(&self) -> (usize, usize) {
        let full = self.primitives.iter().map(|p| p.index_count as usize / 3).sum();
        let lod =
            self.primitives.iter().map(|p| p.lod.as_ref().map_or(p.index_count, |l| l.index_count) as usize / 3).sum();
        (full, lod)
    }

    /// Triangles at each level (a primitive without a level counting its
    /// next finer one).
    pub fn level_triangles(&self) -> [u32; LEVELS] {
        std::array::from_fn(|level| self.primitives.iter().map(|p| p.mesh(level).2 / 3).sum())
    }
}

impl GpuPrimitive {
    /// `default_material`: what a primitive without a material (the last
    /// of the model's material bind groups) is drawn with.
    fn upload(device: &wgpu::Device, model: &Model, p: &Primitive, default_material: &Material) -> GpuPrimitive {
        let material = p.material.unwrap_or(model.materials.len());
        let kind = MeshKind::of(model.materials.get(material).unwrap_or(default_material));
        // An opaque textured primitive's coarse level carries its base
        // colour texture in its vertex colours (the reduced level, seen
        // nearer, keeps the texture and its seams).
        let texture = model
            .materials
            .get(material)
            .filter(|_| kind.alpha == Alpha::Opaque)
            .and_then(|m| m.base_color_texture)
            .and_then(|t| model.textures.get(t));
        let centroid =
            p.vertices.iter().map(|v| Vec3::from_array(v.position)).sum::<Vec3>() / p.vertices.len().max(1) as f32;
        // The slot with the most weight on the vertex nearest the centroid.
        let anchor = p
            .vertices
            .iter()
            .min_by(|a, b| {
                let d = |v: &Vertex| (Vec3::from_array(v.position) - centroid).length_squared();
                d(a).total_cmp(&d(b))
            })
            .map_or(0, |v| {
                let k = (0..4).max_by(|&a, &b| v.weights[a].total_cmp(&v.weights[b])).unwrap_or(0);
                v.joints[k] as usize
            });
        GpuPrimitive {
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
            material,
            kind,
            centroid,
            anchor,
            baked_lod: texture.is_some(),
            lod: (kind.alpha != Alpha::Blend)
                .then(|| lod_mesh(&p.vertices, &p.indices, 4, 0.02, None))
                .flatten()
                .map(|(vertices, indices)| Lod::upload(device, &vertices, &indices, "reduced detail")),
            coarse: (kind.alpha != Alpha::Blend)
                .then(|| lod_mesh(&p.vertices, &p.indices, 16, 0.08, texture))
                .flatten()
                .map(|(vertices, indices)| Lod::upload(device, &vertices, &indices, "coarse detail")),
        }
    }
}

/// One bind group per material of `model`, then one for the default
/// material (of primitives without one).
fn upload_materials(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    layouts: &Layouts,
    defaults: &MaterialDefaults,
    model: &Model,
    baked: bool,
) -> Vec<wgpu::BindGroup> {
    // Base colour textures are sRGB-encoded, normal maps linear: each
    // image is uploaded in the encodings its materials read it with.
    let mut srgb: Vec<Option<wgpu::TextureView>> = vec![None; model.textures.len()];
    let mut linear: Vec<Option<wgpu::TextureView>> = vec![None; model.textures.len()];
    let mut view = |i: usize, is_srgb: bool| {
        let (views, format) = if is_srgb {
            (&mut srgb, wgpu::TextureFormat::Rgba8UnormSrgb)
        } else {
            (&mut linear, wgpu::TextureFormat::Rgba8Unorm)
        };
        views[i]
            .get_or_insert_with(|| {
                let t = &model.textures[i];
                upload_texture(device, queue, t.width, t.height, &t.rgba, format, &format!("texture {i}"))
            })
            .clone()
    };
    let default_material = Material::default();
    let mut materials: Vec<wgpu::BindGroup> = Vec::new();
    for m in model.materials.iter().chain([&default_material]) {
        let (base, normal) = if baked {
            (defaults.white.clone(), defaults.flat_normal.clone())
        } else {
            (
                m.base_color_texture.map_or_else(|| defaults.white.clone(), |t| view(t, true)),
                m.normal_texture.map_or_else(|| defaults.flat_normal.clone(), |t| view(t, false)),
            )
        };
        let rough = match m.metallic_roughness_texture {
            Some(t) if !baked => view(t, false),
            _ => defaults.white_linear.clone(),
        };
        let cutoff = match m.alpha_mode {
            AlphaMode::Mask { cutoff } => cutoff,
            // Blended surfaces cast the shadow of their half-opaque texels.
            AlphaMode::Blend => 0.5,
            AlphaMode::Opaque => 0.0,
        };
        let has_normal = if m.normal_texture.is_some() && !baked { 1.0 } else { 0.0 };
        // −1: no roughness map, the fixed highlight (material.wgsl).
        let roughness = if m.metallic_roughness_texture.is_some() { m.roughness.clamp(0.0, 1.0) } else { -1.0 };
        let uniform: [f32; 8] = [
            m.base_color.x,
            m.base_color.y,
            m.base_color.z,
            m.base_color.w,
            cutoff,
            m.normal_scale,
            has_normal,
            roughness,
        ];
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("material"),
            contents: bytemuck::cast_slice(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        materials.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("material"),
            layout: &layouts.material,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&base) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&defaults.sampler) },
                wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(&normal) },
                wgpu::BindGroupEntry { binding: 4, resource: wgpu::BindingResource::TextureView(&rough) },
            ],
        }));
    }
    materials
}

/// What every material's bind group shares: the texture sampler and the
/// 1×1 textures a material without its own reads.
pub(crate) struct MaterialDefaults {
    sampler: wgpu::Sampler,
    white: wgpu::TextureView,
    white_linear: wgpu::TextureView,
    flat_normal: wgpu::TextureView,
}

impl MaterialDefaults {
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> MaterialDefaults {
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("material"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let white =
            upload_texture(device, queue, 1, 1, &[255, 255, 255, 255], wgpu::TextureFormat::Rgba8UnormSrgb, "white");
        let white_linear = upload_texture(
            device,
            queue,
            1,
            1,
            &[255, 255, 255, 255],
            wgpu::TextureFormat::Rgba8Unorm,
            "white (linear)",
        );
        // (0, 0, 1) in tangent space: the normal a missing normal map leaves.
        let flat_normal =
            upload_texture(device, queue, 1, 1, &[128, 128, 255, 255], wgpu::TextureFormat::Rgba8Unorm, "flat normal");
        MaterialDefaults { sampler, white, white_linear, flat_normal }
    }
}

/// Triangles below which a primitive gets no reduced level of detail.
#[cfg(not(target_family = "wasm"))]
const LOD_MIN_TRIANGLES: usize = 512;

/// A simplified mesh (about 1/`divisor` of the triangles, within `error`
/// of the mesh's extent: the reduced level 1/4 within 2 %, the coarse 1/16
/// within 8 %) with only the vertices it uses, or `None` where that would
/// not save at least 40 % of the triangles. meshoptimizer is C++, which the
/// web build does not compile (no clang for wasm32 here): there the reduced
/// and coarse levels are the full mesh.
///
/// With a base colour `texture` the mesh is simplified as if its texture
/// seams were not there (vertices at one position welded): seams kept
/// vertex for vertex were most of a coarse dog's vertices, and on a
/// software rasteriser a crowd pays per vertex. The texture then cannot be
/// sampled across the welded seams, so it goes into the vertex colours
/// instead (the mean of the texels around each vertex, as light), and the
/// level is drawn with the material's maps left out.
#[cfg(not(target_family = "wasm"))]
fn lod_mesh(
    vertices: &[Vertex],
    indices: &[u32],
    divisor: usize,
    error: f32,
    texture: Option<&crate::model::TextureImage>,
) -> Option<(Vec<Vertex>, Vec<u32>)> {
    if indices.len() < 3 * LOD_MIN_TRIANGLES {
        return None;
    }
    let target = indices.len() / divisor / 3 * 3;
    // With a texture: one vertex per position (meshoptimizer keeps every
    // position two vertices share as a seam, even an unused one).
    let welded: Option<(Vec<Vertex>, Vec<u32>)> = texture.map(|_| {
        let mut first = std::collections::HashMap::with_capacity(vertices.len());
        let mut unique = Vec::new();
        let canonical: Vec<u32> = vertices
            .iter()
            .map(|v| {
                *first.entry(v.position.map(f32::to_bits)).or_insert_with(|| {
                    unique.push(*v);
                    (unique.len() - 1) as u32
                })
            })
            .collect();
        (unique, indices.iter().map(|&i| canonical[i as usize]).collect())
    });
    let (vertices, source) = match &welded {
        Some((v, i)) => (&v[..], &i[..]),
        None => (vertices, indices),
    };
    let adapter = meshopt::VertexDataAdapter::new(bytemuck::cast_slice(vertices), size_of::<Vertex>(), 0).ok()?;
    let mut lod = meshopt::simplify(source, &adapter, target, error, meshopt::SimplifyOptions::empty(), None);
    if lod.len() < 3 || lod.len() * 10 > indices.len() * 6 {
        return None;
    }
    let mut used = vertices.to_vec();
    let n = meshopt::optimize_vertex_fetch_in_place(&mut lod, &mut used);
    used.truncate(n);
    if let Some(t) = texture {
        // A few texels round the vertex (±√divisor): the texture's colour
        // there without its finest noise.
        let reach = (divisor as f32).sqrt() as i64;
        for v in &mut used {
            let c = texel_mean(t, v.uv, reach);
            for (channel, c) in v.color.iter_mut().zip(c) {
                *channel *= c;
            }
        }
    }
    tracing::debug!(divisor, triangles = lod.len() / 3, vertices = n, of_vertices = vertices.len(), "level of detail");
    Some((used, lod))
}

/// The mean linear colour of `t`'s texels within `reach` of `uv` (wrapping).
#[cfg(not(target_family = "wasm"))]
fn texel_mean(t: &crate::model::TextureImage, uv: [f32; 2], reach: i64) -> [f32; 3] {
    let (w, h) = (i64::from(t.width.max(1)), i64::from(t.height.max(1)));
    let (cx, cy) = ((uv[0] * w as f32).floor() as i64, (uv[1] * h as f32).floor() as i64);
    let mut sum = [0.0f32; 3];
    let mut n = 0.0;
    for y in cy - reach..=cy + reach {
        for x in cx - reach..=cx + reach {
            let i = ((y.rem_euclid(h) * w + x.rem_euclid(w)) * 4) as usize;
            for (k, s) in sum.iter_mut().enumerate() {
                *s += srgb_to_linear(t.rgba.get(i + k).copied().unwrap_or(255));
            }
            n += 1.0;
        }
    }
    sum.map(|s| s / n)
}

#[cfg(target_family = "wasm")]
fn lod_mesh(
    _: &[Vertex],
    _: &[u32],
    _: usize,
    _: f32,
    _: Option<&crate::model::TextureImage>,
) -> Option<(Vec<Vertex>, Vec<u32>)> {
    None
}

fn srgb_to_linear(b: u8) -> f32 {
    let v = f32::from(b) / 255.0;
    if v <= 0.040_45 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
}

fn upload_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    width: u32,
    height: u32,
    rgba: &[u8],
    format: wgpu::TextureFormat,
    label: &str,
) -> wgpu::TextureView {
    let levels = 32 - width.max(height).max(1).leading_zeros();
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: levels,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let srgb = format.is_srgb();
    let (mut w, mut h, mut level) = (width, height, rgba.to_vec());
    for mip in 0..levels {
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: mip,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &level,
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(w * 4), rows_per_image: Some(h) },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        if mip + 1 < levels {
            (level, w, h) = half_size(&level, w, h, srgb);
        }
    }
    texture.create_view(&wgpu::TextureViewDescriptor::default())
}

/// The next mipmap of an RGBA8 image: each texel the mean of (up to) 2 × 2,
/// colour averaged as light (in linear space) when the image is sRGB.
fn half_size(rgba: &[u8], w: u32, h: u32, srgb: bool) -> (Vec<u8>, u32, u32) {
    let lut: Vec<f32> = (0..=255u8).map(|b| if srgb { srgb_to_linear(b) } else { f32::from(b) / 255.0 }).collect();
    // Where each byte's rounding interval ends, as light: encoding is a
    // search in these (a powf per texel made a 1024² map's chain take a
    // noticeable moment in a web page).
    let edges: Vec<f32> = (0..255u16)
        .map(|b| {
            let v = (f32::from(b) + 0.5) / 255.0;
            if !srgb {
                v
            } else if v <= 0.040_45 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
        .collect();
    let encode = |v: f32| edges.partition_point(|&e| e <= v) as u8;
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut out = Vec::with_capacity((nw * nh * 4) as usize);
    for y in 0..nh {
        for x in 0..nw {
            for c in 0..4 {
                let mut sum = 0.0;
                let mut n = 0.0;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (sx, sy) = ((2 * x + dx).min(w - 1), (2 * y + dy).min(h - 1));
                    let b = rgba[((sy * w + sx) * 4 + c) as usize];
                    // Alpha is coverage, averaged as it is.
                    sum += if c == 3 { f32::from(b) / 255.0 } else { lut[b as usize] };
                    n += 1.0;
                }
                let mean = sum / n;
                out.push(if c == 3 { (mean * 255.0).round() as u8 } else { encode(mean) });
            }
        }
    }
    (out, nw, nh)
}

#[cfg(test)]
mod mip_tests {
    use super::half_size;

    #[test]
    fn a_mipmap_averages_light_not_bytes() {
        // Black and white texels: half the light is sRGB 188, not 128.
        let rgba = [0, 0, 0, 255, 255, 255, 255, 255, 0, 0, 0, 0, 255, 255, 255, 0];
        let (srgb, w, h) = half_size(&rgba, 2, 2, true);
        assert_eq!((w, h), (1, 1));
        assert_eq!(srgb, vec![188, 188, 188, 128]);
        // Linear data (normals, roughness) averages as it is.
        assert_eq!(half_size(&rgba, 2, 2, false).0, vec![128, 128, 128, 128]);
        // Odd sizes keep their last row and column; 1 × N halves to 1 × N/2.
        let (_, w, h) = half_size(&[7; 4 * 3 * 5], 3, 5, true);
        assert_eq!((w, h), (1, 2));
        let (_, w, h) = half_size(&[7; 4 * 4], 1, 4, false);
        assert_eq!((w, h), (1, 2));
    }
}

#[cfg(all(test, not(target_family = "wasm")))]
mod lod_tests {
    use super::{Vertex, lod_mesh};
    use crate::model::TextureImage;

    /// A 32 × 32 quad grid over x, z in [−1, 1], its left and right halves
    /// separate charts (the seam's vertices doubled), left on the red half
    /// of a 64 × 1 texture, right on the blue half.
    fn seamed_grid() -> (Vec<Vertex>, Vec<u32>) {
        let n = 32;
        let mut vertices = Vec::new();
        let mut index = std::collections::HashMap::new();
        let mut indices = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let right = i >= n / 2;
                let mut corner = |ci: usize, cj: usize| {
                    *index.entry((ci, cj, right)).or_insert_with(|| {
                        let (x, z) = (ci as f32 / n as f32 * 2.0 - 1.0, cj as f32 / n as f32 * 2.0 - 1.0);
                        vertices.push(Vertex {
                            position: [x, (3.0 * x).sin() * 0.2 + (2.0 * z).cos() * 0.2, z],
                            normal: [0.0, 1.0, 0.0],
                            uv: [if right { 0.75 } else { 0.25 }, 0.5],
                            color: [1.0; 4],
                            joints: [0; 4],
                            weights: [1.0, 0.0, 0.0, 0.0],
                            tangent: [1.0, 0.0, 0.0, 1.0],
                        });
                        vertices.len() as u32 - 1
                    })
                };
                let (a, b, c, d) = (corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1));
                indices.extend_from_slice(&[a, b, c, a, c, d]);
            }
        }
        (vertices, indices)
    }

    #[test]
    fn a_textured_level_of_detail_is_welded_and_carries_the_texture_in_its_colours() {
        let (vertices, indices) = seamed_grid();
        let rgba = (0..64).flat_map(|x| if x < 32 { [255, 0, 0, 255] } else { [0, 0, 255, 255] }).collect();
        let texture = TextureImage { width: 64, height: 1, rgba };
        let (plain, _) = lod_mesh(&vertices, &indices, 4, 0.02, None).expect("a reduced level");
        let (baked, lod) = lod_mesh(&vertices, &indices, 4, 0.02, Some(&texture)).expect("a reduced level");
        assert!(lod.iter().all(|&i| (i as usize) < baked.len()));
        // No position twice: the seam is gone, and with it its doubled vertices.
        let mut positions: Vec<[u32; 3]> = baked.iter().map(|v| v.position.map(f32::to_bits)).collect();
        positions.sort_unstable();
        positions.dedup();
        assert_eq!(positions.len(), baked.len(), "a position appears twice");
        assert!(baked.len() < plain.len(), "welded {} vertices, seamed {}", baked.len(), plain.len());
        // Each side has its chart's colour (the seam's vertices, one of
        // either chart's, whichever came first).
        for v in &baked {
            let [r, _, b, _] = v.color;
            if v.position[0] < -0.1 {
                assert!(r > 0.9 && b < 0.1, "left vertex {:?}: {:?}", v.position, v.color);
            } else if v.position[0] > 0.1 {
                assert!(b > 0.9 && r < 0.1, "right vertex {:?}: {:?}", v.position, v.color);
            }
        }
        // Without a texture the colours are left alone.
        assert!(plain.iter().all(|v| v.color == [1.0; 4]));
    }
}
