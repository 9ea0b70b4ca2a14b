//! CPU-side glTF characters: node hierarchy, primitives, skins, materials.
//!
//! Everything a draw needs is validated here, once, so the renderer never
//! meets a malformed file. All skinned and rigid primitives of a model share
//! one *matrix palette*: each skin owns a range of slots (one per joint) and
//! each rigidly attached primitive owns one slot (its node's world matrix);
//! vertex joint indices already point into that palette.

use std::path::{Path, PathBuf};

use glam::{Mat4, Vec2, Vec3, Vec4};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Semantic;

use crate::error::GltfError;

/// One vertex as the GPU reads it (112 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
    /// Linear RGBA, multiplied with the material's base colour.
    pub color: [f32; 4],
    /// Palette slots; unused slots have weight 0.
    pub joints: [u32; 4],
    pub weights: [f32; 4],
    /// Tangent (xyz) and bitangent sign (w) for normal maps: the glTF
    /// `TANGENT` attribute, or MikkTSpace where a normal-mapped primitive
    /// has none; `[1, 0, 0, 1]` where no normal map needs one.
    pub tangent: [f32; 4],
}

/// A node of the glTF hierarchy.
#[derive(Clone, Debug)]
pub struct Node {
    pub name: Option<String>,
    pub parent: Option<usize>,
    /// Local transform relative to the parent (bind/rest state of the file).
    pub local: Mat4,
}

/// A skin: joint nodes and their inverse bind matrices.
#[derive(Clone, Debug)]
pub struct Skin {
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<Mat4>,
    /// First palette slot of this skin's joints.
    pub palette_offset: usize,
}

/// How a material's alpha is used (glTF `alphaMode`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlphaMode {
    /// Alpha ignored.
    Opaque,
    /// Fragments with alpha below `cutoff` are discarded (in the shadow too).
    Mask { cutoff: f32 },
    /// Blended over what is behind, drawn after the opaque scene, back to front.
    Blend,
}

/// The part of a material this renderer uses.
#[derive(Clone, Debug)]
pub struct Material {
    pub base_color: Vec4,
    /// Index into [`Model::textures`].
    pub base_color_texture: Option<usize>,
    pub alpha_mode: AlphaMode,
    /// Both faces drawn (else back faces are culled).
    pub double_sided: bool,
    /// Tangent-space normal map: index into [`Model::textures`].
    pub normal_texture: Option<usize>,
    /// glTF `normalTexture.scale`: scales the map's X and Y.
    pub normal_scale: f32,
    /// glTF `metallicRoughnessTexture` (roughness in G): index into
    /// [`Model::textures`]. With one, the highlight follows the roughness;
    /// without, every material keeps the renderer's one fixed highlight.
    pub metallic_roughness_texture: Option<usize>,
    /// glTF `roughnessFactor`.
    pub roughness: f32,
}

impl Default for Material {
    /// The glTF default material: white, opaque, single-sided.
    fn default() -> Self {
        Material {
            base_color: Vec4::ONE,
            base_color_texture: None,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
            normal_texture: None,
            normal_scale: 1.0,
            metallic_roughness_texture: None,
            roughness: 1.0,
        }
    }
}

/// An RGBA8 (sRGB-encoded) image.
#[derive(Clone, Debug)]
pub struct TextureImage {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// One drawable triangle list.
#[derive(Clone, Debug)]
pub struct Primitive {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    pub material: Option<usize>,
    /// The node that instantiates the mesh.
    pub node: usize,
}

/// What fills one palette slot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PaletteSlot {
    /// `world(joint node) · inverse_bind`.
    Joint { node: usize, skin: usize, joint: usize },
    /// `world(node)` of a rigid (unskinned) mesh node.
    Rigid { node: usize },
}

/// A loaded character.
#[derive(Clone, Debug)]
pub struct Model {
    /// Where it came from (for messages).
    pub source: PathBuf,
    pub nodes: Vec<Node>,
    pub skins: Vec<Skin>,
    pub materials: Vec<Material>,
    pub textures: Vec<TextureImage>,
    pub primitives: Vec<Primitive>,
    pub palette: Vec<PaletteSlot>,
}

impl Model {
    /// Loads a `.glb` or `.gltf` file (external buffers resolved next to it).
    pub fn load(path: impl AsRef<Path>) -> Result<Model, GltfError> {
        let path = path.as_ref();
        let bytes =
            read_limited(path).map_err(|problem| GltfError::Unsupported { file: path.to_path_buf(), problem })?;
        let gltf = parse_gltf(&bytes, path)?;
        drop(bytes);
        Model::from_gltf(path, gltf, path.parent())
    }

    /// Loads a glTF from memory; `name` is used in error messages.
    pub fn from_slice(bytes: &[u8], name: impl AsRef<Path>) -> Result<Model, GltfError> {
        let name = name.as_ref();
        Model::from_gltf(name, parse_gltf(bytes, name)?, None)
    }

    fn from_gltf(file: &Path, mut gltf: gltf::Gltf, base: Option<&Path>) -> Result<Model, GltfError> {
        // External files are size-checked before the `gltf` crate reads them whole.
        for b in gltf.document.buffers() {
            if let gltf::buffer::Source::Uri(uri) = b.source()
                && !uri.starts_with("data:")
            {
                let p = base.unwrap_or(Path::new(".")).join(uri);
                check_external(&p).map_err(|problem| GltfError::Unsupported {
                    file: file.to_path_buf(),
                    problem: format!("buffer {}: {problem}", b.index()),
                })?;
            }
        }
        let buffers = gltf::import_buffers(&gltf.document, base, gltf.blob.take())
            .map_err(|source| GltfError::Read { file: file.to_path_buf(), source })?;
        // Images are decoded by content, not by the declared MIME type: the
        // shared Dog.glb declares image/jpeg for PNG data.
        let mut images = Vec::new();
        for img in gltf.document.images() {
            let bad = |p: String| GltfError::Unsupported {
                file: file.to_path_buf(),
                problem: format!("image {}: {p}", img.index()),
            };
            let bytes: Vec<u8> = match img.source() {
                gltf::image::Source::View { view, .. } => buffers
                    .get(view.buffer().index())
                    .and_then(|data| data.0.get(view.offset()..view.offset().checked_add(view.length())?))
                    .ok_or_else(|| bad("buffer view out of range".into()))?
                    .to_vec(),
                gltf::image::Source::Uri { uri, .. } => {
                    if uri.starts_with("data:") {
                        return Err(bad("data-URI images are not supported; embed them in a .glb".into()));
                    }
                    let p = base.unwrap_or(Path::new(".")).join(uri);
                    read_limited(&p).map_err(bad)?
                }
            };
            let decoded = image::load_from_memory(&bytes).map_err(|e| bad(format!("cannot decode: {e}")))?;
            if decoded.width() > MAX_TEXTURE_SIZE || decoded.height() > MAX_TEXTURE_SIZE {
                return Err(bad(format!(
                    "{} × {} pixels; textures of at most {MAX_TEXTURE_SIZE} × {MAX_TEXTURE_SIZE} are drawn",
                    decoded.width(),
                    decoded.height()
                )));
            }
            let rgba = decoded.to_rgba8();
            images.push(TextureImage { width: rgba.width(), height: rgba.height(), rgba: rgba.into_raw() });
        }
        Model::from_document(file, &gltf.document, &buffers, images)
    }

    fn from_document(
        file: &Path,
        doc: &gltf::Document,
        buffers: &[gltf::buffer::Data],
        textures: Vec<TextureImage>,
    ) -> Result<Model, GltfError> {
        let bad = |problem: String| GltfError::Unsupported { file: file.to_path_buf(), problem };

        let mut nodes: Vec<Node> = doc
            .nodes()
            .map(|n| Node {
                name: n.name().map(str::to_string),
                parent: None,
                local: Mat4::from_cols_array_2d(&n.transform().matrix()),
            })
            .collect();
        for n in doc.nodes() {
            for c in n.children() {
                if nodes[c.index()].parent.is_some() {
                    return Err(bad(format!("node {} has more than one parent", c.index())));
                }
                nodes[c.index()].parent = Some(n.index());
            }
        }
        if topological_order(&nodes).is_none() {
            return Err(bad("the node hierarchy has a cycle".into()));
        }

        let materials: Vec<Material> = doc
            .materials()
            .map(|m| {
                let pbr = m.pbr_metallic_roughness();
                let alpha_mode = match m.alpha_mode() {
                    gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
                    gltf::material::AlphaMode::Mask => AlphaMode::Mask { cutoff: m.alpha_cutoff().unwrap_or(0.5) },
                    gltf::material::AlphaMode::Blend => AlphaMode::Blend,
                };
                let normal = m.normal_texture();
                Material {
                    base_color: Vec4::from_array(pbr.base_color_factor()),
                    base_color_texture: pbr.base_color_texture().map(|t| t.texture().source().index()),
                    alpha_mode,
                    double_sided: m.double_sided(),
                    normal_scale: normal.as_ref().map_or(1.0, |t| t.scale()),
                    normal_texture: normal.map(|t| t.texture().source().index()),
                    metallic_roughness_texture: pbr.metallic_roughness_texture().map(|t| t.texture().source().index()),
                    roughness: pbr.roughness_factor(),
                }
            })
            .collect();

        let mut palette = Vec::new();
        let mut skins = Vec::new();
        for skin in doc.skins() {
            let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
            if joints.is_empty() {
                return Err(bad(format!("skin {} has no joints", skin.index())));
            }
            if let Some(a) = skin.inverse_bind_matrices() {
                check_accessor(&a, buffers, &[(DataType::F32, Dimensions::Mat4)])
                    .map_err(|p| bad(format!("skin {}: inverse bind matrices: {p}", skin.index())))?;
            }
            let reader = skin.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let inverse_bind: Vec<Mat4> = match reader.read_inverse_bind_matrices() {
                Some(m) => m.map(|c| Mat4::from_cols_array_2d(&c)).collect(),
                None => vec![Mat4::IDENTITY; joints.len()],
            };
            if inverse_bind.len() != joints.len() {
                return Err(bad(format!(
                    "skin {} has {} joints but {} inverse bind matrices",
                    skin.index(),
                    joints.len(),
                    inverse_bind.len()
                )));
            }
            let palette_offset = palette.len();
            for (k, &node) in joints.iter().enumerate() {
                palette.push(PaletteSlot::Joint { node, skin: skin.index(), joint: k });
            }
            skins.push(Skin { joints, inverse_bind, palette_offset });
        }

        let mut primitives = Vec::new();
        for node in doc.nodes() {
            let Some(mesh) = node.mesh() else { continue };
            let mesh_name = mesh.name().map_or_else(|| format!("{}", mesh.index()), |n| format!("'{n}'"));
            let skin = node.skin().map(|s| s.index());
            let mut rigid_slot = None;
            for prim in mesh.primitives() {
                let what = format!("mesh {mesh_name} primitive {}", prim.index());
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    return Err(bad(format!("{what} has mode {:?}; only triangle lists are supported", prim.mode())));
                }
                check_primitive(&prim, buffers).map_err(|p| bad(format!("{what}: {p}")))?;
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let positions: Vec<Vec3> = reader
                    .read_positions()
                    .ok_or_else(|| bad(format!("{what} has no POSITION attribute")))?
                    .map(Vec3::from_array)
                    .collect();
                let n = positions.len();
                if n == 0 {
                    return Err(bad(format!("{what} has no vertices")));
                }
                let indices: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..n as u32).collect(),
                };
                if !indices.len().is_multiple_of(3) {
                    return Err(bad(format!("{what} has {} indices, not a multiple of 3", indices.len())));
                }
                if let Some(&i) = indices.iter().find(|&&i| i as usize >= n) {
                    return Err(bad(format!("{what}: index {i} is out of range for {n} vertices")));
                }
                let normals: Vec<Vec3> = match reader.read_normals() {
                    Some(it) => it.map(Vec3::from_array).collect(),
                    None => smooth_normals(&positions, &indices),
                };
                let uvs: Vec<Vec2> = match reader.read_tex_coords(0) {
                    Some(t) => t.into_f32().map(Vec2::from_array).collect(),
                    None => vec![Vec2::ZERO; n],
                };
                let colors: Vec<Vec4> = match reader.read_colors(0) {
                    Some(c) => c.into_rgba_f32().map(Vec4::from_array).collect(),
                    None => vec![Vec4::ONE; n],
                };
                let material = prim.material().index();
                if let Some(m) = material
                    && [
                        materials[m].base_color_texture,
                        materials[m].normal_texture,
                        materials[m].metallic_roughness_texture,
                    ]
                    .iter()
                    .any(|t| t.is_some_and(|t| t >= textures.len()))
                {
                    return Err(bad(format!("{what}: material {m} names a missing texture")));
                }
                let normal_mapped = material.is_some_and(|m| materials[m].normal_texture.is_some());
                let tangents: Vec<Vec4> = match reader.read_tangents() {
                    Some(t) => t.map(Vec4::from_array).collect(),
                    None if normal_mapped => mikktspace_tangents(&positions, &normals, &uvs, &indices),
                    None => vec![Vec4::new(1.0, 0.0, 0.0, 1.0); n],
                };
                for (attr, len) in [
                    ("NORMAL", normals.len()),
                    ("TEXCOORD_0", uvs.len()),
                    ("COLOR_0", colors.len()),
                    ("TANGENT", tangents.len()),
                ] {
                    if len != n {
                        return Err(bad(format!("{what}: {attr} has {len} entries for {n} vertices")));
                    }
                }
                // Skinned primitive: joints point into this skin's palette range.
                // Otherwise the primitive follows its node rigidly (one slot).
                let skinning = match (skin, reader.read_joints(0), reader.read_weights(0)) {
                    (Some(s), Some(j), Some(w)) => {
                        let j: Vec<[u16; 4]> = j.into_u16().collect();
                        let w: Vec<[f32; 4]> = w.into_f32().collect();
                        if j.len() != n || w.len() != n {
                            return Err(bad(format!("{what}: JOINTS_0/WEIGHTS_0 do not have {n} entries")));
                        }
                        let count = skins[s].joints.len();
                        let off = skins[s].palette_offset as u32;
                        let mut out = Vec::with_capacity(n);
                        for (v, (jj, ww)) in j.iter().zip(&w).enumerate() {
                            let sum: f32 = ww.iter().sum();
                            // Also rejects NaN weights.
                            if sum.is_nan() || sum <= 1e-6 {
                                return Err(bad(format!("{what}: vertex {v} has no skin weight")));
                            }
                            let mut joints = [0u32; 4];
                            for k in 0..4 {
                                if ww[k] > 0.0 && jj[k] as usize >= count {
                                    return Err(bad(format!(
                                        "{what}: vertex {v} uses joint {} but the skin has {count}",
                                        jj[k]
                                    )));
                                }
                                joints[k] = off + (jj[k] as u32).min(count as u32 - 1);
                            }
                            out.push((joints, ww.map(|x| x / sum)));
                        }
                        out
                    }
                    _ => {
                        let slot = *rigid_slot.get_or_insert_with(|| {
                            palette.push(PaletteSlot::Rigid { node: node.index() });
                            palette.len() as u32 - 1
                        });
                        vec![([slot, slot, slot, slot], [1.0, 0.0, 0.0, 0.0]); n]
                    }
                };
                let vertices = (0..n)
                    .map(|i| Vertex {
                        position: positions[i].to_array(),
                        normal: normals[i].normalize_or(Vec3::Y).to_array(),
                        uv: uvs[i].to_array(),
                        color: colors[i].to_array(),
                        joints: skinning[i].0,
                        weights: skinning[i].1,
                        tangent: tangents[i].to_array(),
                    })
                    .collect();
                primitives.push(Primitive { vertices, indices, material, node: node.index() });
            }
        }
        if primitives.is_empty() {
            return Err(bad("the file has no mesh to draw".into()));
        }
        tracing::debug!(file = %file.display(), nodes = nodes.len(), primitives = primitives.len(), palette = palette.len(), "loaded glTF");
        Ok(Model { source: file.to_path_buf(), nodes, skins, materials, textures, primitives, palette })
    }

    /// Index of the first node called `name`.
    pub fn node_index(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name.as_deref() == Some(name))
    }

    /// Local transforms of the file's own rest state.
    pub fn rest_locals(&self) -> Vec<Mat4> {
        self.nodes.iter().map(|n| n.local).collect()
    }

    /// World transforms of all nodes from local transforms (forward kinematics).
    pub fn world_from_locals(&self, locals: &[Mat4]) -> Vec<Mat4> {
        let mut world = vec![Mat4::IDENTITY; self.nodes.len()];
        let order = topological_order(&self.nodes).expect("validated at load");
        for i in order {
            world[i] = match self.nodes[i].parent {
                Some(p) => world[p] * locals[i],
                None => locals[i],
            };
        }
        world
    }

    /// World transforms of all nodes in the file's rest state.
    pub fn rest_world(&self) -> Vec<Mat4> {
        self.world_from_locals(&self.rest_locals())
    }

    /// Fills the matrix palette from node world transforms; `placement`
    /// moves the whole model in the scene.
    pub fn palette_from_world(&self, node_world: &[Mat4], placement: Mat4, out: &mut Vec<Mat4>) {
        out.clear();
        out.extend(self.palette.iter().map(|slot| match *slot {
            PaletteSlot::Joint { node, skin, joint } => {
                placement * node_world[node] * self.skins[skin].inverse_bind[joint]
            }
            PaletteSlot::Rigid { node } => placement * node_world[node],
        }));
    }

    /// Model-space bounds of the rest pose (skinned positions).
    pub fn rest_bounds(&self) -> (Vec3, Vec3) {
        let mut palette = Vec::new();
        self.palette_from_world(&self.rest_world(), Mat4::IDENTITY, &mut palette);
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in &self.primitives {
            for v in &p.vertices {
                let q = skin_position(v, &palette);
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        (lo, hi)
    }

    pub fn triangle_count(&self) -> usize {
        self.primitives.iter().map(|p| p.indices.len() / 3).sum()
    }
}

/// Linear-blend skinning of one vertex position on the CPU: exactly what
/// `shaders/mesh.wgsl` computes (used by tests and bounds).
pub fn skin_position(v: &Vertex, palette: &[Mat4]) -> Vec3 {
    let p = Vec3::from_array(v.position).extend(1.0);
    let mut out = Vec4::ZERO;
    for k in 0..4 {
        if v.weights[k] != 0.0 {
            out += v.weights[k] * (palette[v.joints[k] as usize] * p);
        }
    }
    out.truncate()
}

/// `gltf::Gltf::from_slice` with one check first: its validation indexes
/// the accessor list with each primitive's POSITION index unchecked (a
/// panic in `gltf-json` 1.4 for an index past the end), so that index is
/// checked before the same validation runs.
fn parse_gltf(bytes: &[u8], file: &Path) -> Result<gltf::Gltf, GltfError> {
    use gltf::json::validation::{Checked, Validate};
    let read = |source| GltfError::Read { file: file.to_path_buf(), source };
    // The gltf crate subtracts the 12-byte header from the GLB's declared
    // length unchecked (an overflow panic in builds with overflow checks):
    // a declared length shorter than the header is refused here.
    if let Some(declared) = bytes.strip_prefix(b"glTF").and_then(|rest| rest.get(4..8)) {
        let declared = u32::from_le_bytes([declared[0], declared[1], declared[2], declared[3]]);
        if declared < 12 {
            return Err(GltfError::Unsupported {
                file: file.to_path_buf(),
                problem: format!("the GLB header declares {declared} bytes, fewer than the 12-byte header itself"),
            });
        }
    }
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(read)?;
    let root = gltf.document.as_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(i) = prim.attributes.get(&Checked::Valid(gltf::json::mesh::Semantic::Positions))
                && i.value() >= root.accessors.len()
            {
                return Err(GltfError::Unsupported {
                    file: file.to_path_buf(),
                    problem: format!(
                        "mesh {m} primitive {p}: POSITION is accessor {}, but the file has {}",
                        i.value(),
                        root.accessors.len()
                    ),
                });
            }
        }
    }
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| errors.push((path(), error)));
    if !errors.is_empty() {
        return Err(read(gltf::Error::Validation(errors)));
    }
    Ok(gltf)
}

/// Largest glTF file, external buffer or image file read (bytes).
pub const MAX_GLTF_BYTES: u64 = 256 << 20;

/// Largest texture side (pixels): what every GPU the renderer targets
/// accepts (wgpu's default limit).
pub const MAX_TEXTURE_SIZE: u32 = 8192;

fn check_external(path: &Path) -> Result<(), String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{} is not a regular file", path.display()));
    }
    if meta.len() > MAX_GLTF_BYTES {
        return Err(format!("{} has {} bytes, more than the {MAX_GLTF_BYTES} read", path.display(), meta.len()));
    }
    Ok(())
}

/// A whole file of at most [`MAX_GLTF_BYTES`]; reading stops at the limit.
fn read_limited(path: &Path) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let err = |e: std::io::Error| format!("cannot read {}: {e}", path.display());
    let mut bytes = Vec::new();
    std::fs::File::open(path).map_err(err)?.take(MAX_GLTF_BYTES + 1).read_to_end(&mut bytes).map_err(err)?;
    if bytes.len() as u64 > MAX_GLTF_BYTES {
        return Err(format!("{} is larger than the {MAX_GLTF_BYTES} bytes read", path.display()));
    }
    Ok(bytes)
}

/// The accessor kinds the `gltf` crate's readers handle for each attribute
/// this renderer reads; anything else reaches an `unreachable!` or a debug
/// assertion inside the crate, so it is rejected first.
fn check_primitive(prim: &gltf::Primitive<'_>, buffers: &[gltf::buffer::Data]) -> Result<(), String> {
    use DataType::{F32, U8, U16, U32};
    use Dimensions::{Scalar, Vec2, Vec3, Vec4};
    if let Some(a) = prim.indices() {
        check_accessor(&a, buffers, &[(U8, Scalar), (U16, Scalar), (U32, Scalar)])
            .map_err(|p| format!("indices: {p}"))?;
    }
    let kinds: [(Semantic, &[(DataType, Dimensions)]); 7] = [
        (Semantic::Positions, &[(F32, Vec3)]),
        (Semantic::Normals, &[(F32, Vec3)]),
        (Semantic::Tangents, &[(F32, Vec4)]),
        (Semantic::TexCoords(0), &[(F32, Vec2), (U8, Vec2), (U16, Vec2)]),
        (Semantic::Colors(0), &[(F32, Vec3), (U8, Vec3), (U16, Vec3), (F32, Vec4), (U8, Vec4), (U16, Vec4)]),
        (Semantic::Joints(0), &[(U8, Vec4), (U16, Vec4)]),
        (Semantic::Weights(0), &[(F32, Vec4), (U8, Vec4), (U16, Vec4)]),
    ];
    for (semantic, allowed) in kinds {
        if let Some(a) = prim.get(&semantic) {
            check_accessor(&a, buffers, allowed).map_err(|p| format!("{semantic:?}: {p}"))?;
        }
    }
    Ok(())
}

/// One of the `allowed` component types and shapes, dense (not sparse),
/// and every element inside its buffer view and the view inside its buffer.
fn check_accessor(
    a: &gltf::Accessor<'_>,
    buffers: &[gltf::buffer::Data],
    allowed: &[(DataType, Dimensions)],
) -> Result<(), String> {
    let (ty, dims) = (a.data_type(), a.dimensions());
    if !allowed.contains(&(ty, dims)) {
        let names: Vec<String> = allowed.iter().map(|(t, d)| format!("{d:?} of {t:?}")).collect();
        return Err(format!("accessor {} is {dims:?} of {ty:?}; expected {}", a.index(), names.join(" or ")));
    }
    if a.sparse().is_some() {
        return Err(format!("accessor {} is sparse, which is not supported", a.index()));
    }
    let view = a.view().ok_or_else(|| format!("accessor {} has no buffer view", a.index()))?;
    let data =
        buffers.get(view.buffer().index()).ok_or_else(|| format!("buffer {} is missing", view.buffer().index()))?;
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    let view_end = view.offset().checked_add(view.length());
    let last = a.count().checked_sub(1).and_then(|n| n.checked_mul(stride));
    let end = last.and_then(|l| l.checked_add(a.offset())).and_then(|l| l.checked_add(size));
    match (view_end, end) {
        _ if stride < size => {
            Err(format!("accessor {}: stride {stride} is smaller than an element ({size} bytes)", a.index()))
        }
        (Some(ve), Some(e)) if ve <= data.len() && e <= view.length() => Ok(()),
        _ => Err(format!(
            "accessor {} ({} elements) does not fit in buffer view {} ({} bytes)",
            a.index(),
            a.count(),
            view.index(),
            view.length()
        )),
    }
}

/// Parents-before-children order, or `None` on a cycle.
fn topological_order(nodes: &[Node]) -> Option<Vec<usize>> {
    let mut depth = vec![usize::MAX; nodes.len()];
    for (i, depth_i) in depth.iter_mut().enumerate() {
        let mut d = 0;
        let mut n = i;
        while let Some(p) = nodes[n].parent {
            d += 1;
            if d > nodes.len() {
                return None;
            }
            n = p;
        }
        *depth_i = d;
    }
    let mut order: Vec<usize> = (0..nodes.len()).collect();
    order.sort_by_key(|&i| depth[i]);
    Some(order)
}

/// MikkTSpace tangents (what the glTF spec asks for when a normal-mapped
/// primitive has no `TANGENT`), one per vertex: where the algorithm splits
/// a vertex the last face's tangent wins, as in other glTF viewers.
fn mikktspace_tangents(positions: &[Vec3], normals: &[Vec3], uvs: &[Vec2], indices: &[u32]) -> Vec<Vec4> {
    struct Mesh<'a> {
        positions: &'a [Vec3],
        normals: &'a [Vec3],
        uvs: &'a [Vec2],
        indices: &'a [u32],
        tangents: Vec<Vec4>,
    }
    impl Mesh<'_> {
        fn vertex(&self, face: usize, vert: usize) -> usize {
            self.indices[face * 3 + vert] as usize
        }
    }
    impl bevy_mikktspace::Geometry for Mesh<'_> {
        fn num_faces(&self) -> usize {
            self.indices.len() / 3
        }
        fn num_vertices_of_face(&self, _face: usize) -> usize {
            3
        }
        fn position(&self, face: usize, vert: usize) -> [f32; 3] {
            self.positions[self.vertex(face, vert)].to_array()
        }
        fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
            self.normals[self.vertex(face, vert)].normalize_or(Vec3::Y).to_array()
        }
        fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
            self.uvs[self.vertex(face, vert)].to_array()
        }
        fn set_tangent(&mut self, tangent: Option<bevy_mikktspace::TangentSpace>, face: usize, vert: usize) {
            if let Some(t) = tangent {
                let v = self.vertex(face, vert);
                // MikkTSpace's bitangent follows increasing v; glTF's follows
                // the image's up (decreasing v, its UV origin is top left), so
                // the sign flips (as in other glTF viewers).
                let [x, y, z, w] = t.tangent_encoded();
                self.tangents[v] = Vec4::new(x, y, z, -w);
            }
        }
    }
    let mut mesh =
        Mesh { positions, normals, uvs, indices, tangents: vec![Vec4::new(1.0, 0.0, 0.0, 1.0); positions.len()] };
    // The error type has no values: generation cannot fail.
    let _ = bevy_mikktspace::generate_tangents(&mut mesh);
    mesh.tangents
}

fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        let n = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        normals[a] += n;
        normals[b] += n;
        normals[c] += n;
    }
    normals.into_iter().map(|n| n.normalize_or(Vec3::Y)).collect()
}
