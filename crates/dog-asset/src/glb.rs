//! The binary glTF 2.0 (`.glb`) writer: one buffer, one mesh with vertex
//! colours, one skin.

use glam::Vec3;

use crate::DogError;
use crate::mesh::{DogMesh, build_mesh};
use crate::skeleton::SkeletonDesc;

/// Builds the dog and encodes it as a binary glTF 2.0 (`.glb`).
pub fn make_dog_glb(skel: &SkeletonDesc) -> Result<Vec<u8>, DogError> {
    let mesh = build_mesh(skel)?;
    encode_glb(skel, &mesh)
}

/// Encodes a skinned mesh on `skel` as `.glb`: one node per joint (local
/// translation and rotation), a mesh node with the skin, inverse bind
/// matrices = inverse bind-world transforms. Any mesh works (tests encode
/// small hand-made ones); its arrays must agree with each other and with
/// the skeleton.
pub fn encode_glb(skel: &SkeletonDesc, mesh: &DogMesh) -> Result<Vec<u8>, DogError> {
    skel.validate()?;
    check_mesh(skel, mesh)?;
    let mut glb = GlbBuilder::default();
    let f32s = |v: &mut Vec<u8>, xs: &[f32]| {
        for x in xs {
            v.extend_from_slice(&x.to_le_bytes());
        }
    };
    let count = mesh.positions.len();
    let mut buf = Vec::new();
    for p in &mesh.positions {
        f32s(&mut buf, &p.to_array());
    }
    let v_pos = glb.view(&buf, Some(34962));
    buf.clear();
    for n in &mesh.normals {
        f32s(&mut buf, &n.to_array());
    }
    let v_nrm = glb.view(&buf, Some(34962));
    buf.clear();
    // A baked coat replaces the vertex colours (glTF multiplies the two);
    // `check_mesh` saw that it comes with texture coordinates and tangents.
    let coat = mesh.coat.as_ref();
    if coat.is_some() {
        for uv in &mesh.uvs {
            f32s(&mut buf, &uv.to_array());
        }
    } else {
        for c in &mesh.colors {
            f32s(&mut buf, &c.to_array());
        }
    }
    let v_col = glb.view(&buf, Some(34962));
    buf.clear();
    for j in &mesh.joints {
        for x in j {
            buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    let v_jnt = glb.view(&buf, Some(34962));
    buf.clear();
    for w in &mesh.weights {
        f32s(&mut buf, w);
    }
    let v_wgt = glb.view(&buf, Some(34962));
    buf.clear();
    for i in &mesh.indices {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    let v_idx = glb.view(&buf, Some(34963));
    buf.clear();
    for m in &skel.bind_world {
        f32s(&mut buf, &m.inverse().to_cols_array());
    }
    let v_ibm = glb.view(&buf, None);
    buf.clear();
    // The coat's views: tangents, then the albedo, normal and roughness maps.
    let coat_views = match coat {
        Some(coat) => {
            for t in &mesh.tangents {
                f32s(&mut buf, &t.to_array());
            }
            let v_tan = glb.view(&buf, Some(34962));
            buf.clear();
            let albedo = glb.view(&jpeg(coat.size, &coat.albedo)?, None);
            let normal = glb.view(&jpeg(coat.size, &coat.normal)?, None);
            let rough = glb.view(&png(coat.size, &coat.roughness)?, None);
            Some((v_tan, albedo, normal, rough))
        }
        None => None,
    };

    let (lo, hi) = mesh
        .positions
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let arr = |v: Vec3| format!("[{},{},{}]", v.x, v.y, v.z);
    let accessors = [
        format!(
            "{{\"bufferView\":{v_pos},\"componentType\":5126,\"count\":{count},\"type\":\"VEC3\",\"min\":{},\"max\":{}}}",
            arr(lo),
            arr(hi)
        ),
        format!("{{\"bufferView\":{v_nrm},\"componentType\":5126,\"count\":{count},\"type\":\"VEC3\"}}"),
        format!(
            "{{\"bufferView\":{v_col},\"componentType\":5126,\"count\":{count},\"type\":\"{}\"}}",
            if coat.is_some() { "VEC2" } else { "VEC4" }
        ),
        format!("{{\"bufferView\":{v_jnt},\"componentType\":5123,\"count\":{count},\"type\":\"VEC4\"}}"),
        format!("{{\"bufferView\":{v_wgt},\"componentType\":5126,\"count\":{count},\"type\":\"VEC4\"}}"),
        format!(
            "{{\"bufferView\":{v_idx},\"componentType\":5125,\"count\":{},\"type\":\"SCALAR\"}}",
            mesh.indices.len()
        ),
        format!("{{\"bufferView\":{v_ibm},\"componentType\":5126,\"count\":{},\"type\":\"MAT4\"}}", skel.names.len()),
    ];
    let mut accessors = accessors.to_vec();
    // The coat: tangents (accessor 7), its three maps (albedo and normals
    // JPEG, roughness PNG), one sampler that mipmaps, and a material that
    // reads them.
    let (attributes, material, textures) = match coat_views {
        Some((v_tan, albedo, normal, rough)) => {
            accessors
                .push(format!("{{\"bufferView\":{v_tan},\"componentType\":5126,\"count\":{count},\"type\":\"VEC4\"}}"));
            let image = |v: usize, mime: &str| format!("{{\"bufferView\":{v},\"mimeType\":\"image/{mime}\"}}");
            (
                "\"POSITION\":0,\"NORMAL\":1,\"TEXCOORD_0\":2,\"TANGENT\":7,\"JOINTS_0\":3,\"WEIGHTS_0\":4",
                concat!(
                    "{\"name\":\"Coat\",\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":0},",
                    "\"metallicFactor\":1,\"roughnessFactor\":1,\"metallicRoughnessTexture\":{\"index\":2}},",
                    "\"normalTexture\":{\"index\":1}}"
                ),
                format!(
                    concat!(
                        ",\"images\":[{},{},{}],",
                        "\"samplers\":[{{\"magFilter\":9729,\"minFilter\":9987,\"wrapS\":33071,\"wrapT\":33071}}],",
                        "\"textures\":[{{\"sampler\":0,\"source\":0}},{{\"sampler\":0,\"source\":1}},{{\"sampler\":0,\"source\":2}}]"
                    ),
                    image(albedo, "jpeg"),
                    image(normal, "jpeg"),
                    image(rough, "png")
                ),
            )
        }
        None => (
            "\"POSITION\":0,\"NORMAL\":1,\"COLOR_0\":2,\"JOINTS_0\":3,\"WEIGHTS_0\":4",
            "{\"name\":\"Coat\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[1,1,1,1],\"metallicFactor\":0,\"roughnessFactor\":0.9}}",
            String::new(),
        ),
    };

    let mut nodes = Vec::new();
    for (j, name) in skel.names.iter().enumerate() {
        let local = match skel.parents[j] {
            Some(p) => skel.bind_world[p].inverse() * skel.bind_world[j],
            None => skel.bind_world[j],
        };
        let (_, r, t) = local.to_scale_rotation_translation();
        let r = r.normalize();
        let children: Vec<String> =
            (0..skel.names.len()).filter(|&c| skel.parents[c] == Some(j)).map(|c| c.to_string()).collect();
        let children =
            if children.is_empty() { String::new() } else { format!(",\"children\":[{}]", children.join(",")) };
        nodes.push(format!(
            "{{\"name\":\"{name}\",\"translation\":{},\"rotation\":[{},{},{},{}]{children}}}",
            arr(t),
            r.x,
            r.y,
            r.z,
            r.w
        ));
    }
    let mesh_node = nodes.len();
    nodes.push("{\"name\":\"Dog\",\"mesh\":0,\"skin\":0}".to_string());
    let roots: Vec<String> = (0..skel.names.len())
        .filter(|&j| skel.parents[j].is_none())
        .map(|j| j.to_string())
        .chain([mesh_node.to_string()])
        .collect();
    let joint_list: Vec<String> = (0..skel.names.len()).map(|j| j.to_string()).collect();
    let json = format!(
        concat!(
            "{{\"asset\":{{\"version\":\"2.0\",\"generator\":\"mann make-dog\"}},",
            "\"scene\":0,\"scenes\":[{{\"name\":\"Dog\",\"nodes\":[{roots}]}}],",
            "\"nodes\":[{nodes}],",
            "\"skins\":[{{\"name\":\"MANN\",\"joints\":[{joints}],\"inverseBindMatrices\":6,\"skeleton\":{root}}}],",
            "\"meshes\":[{{\"name\":\"Dog\",\"primitives\":[{{\"attributes\":{{{attributes}}},\"indices\":5,\"material\":0}}]}}],",
            "\"materials\":[{material}]{textures},",
            "\"accessors\":[{accessors}],",
            "\"bufferViews\":[{views}],",
            "\"buffers\":[{{\"byteLength\":{bin_len}}}]}}"
        ),
        roots = roots.join(","),
        nodes = nodes.join(","),
        joints = joint_list.join(","),
        root = roots[0],
        accessors = accessors.join(","),
        attributes = attributes,
        material = material,
        textures = textures,
        views = glb.views_json(),
        bin_len = glb.bin_len(),
    );
    Ok(glb.finish(json))
}

/// The binary part of a `.glb` being written: one buffer of 4-byte aligned
/// views, and the container around the JSON at the end.
#[derive(Default)]
pub(crate) struct GlbBuilder {
    bin: Vec<u8>,
    views: Vec<String>,
}

impl GlbBuilder {
    /// Appends `bytes` as a buffer view (4-byte aligned); returns its index.
    pub(crate) fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let target = target.map_or(String::new(), |t| format!(",\"target\":{t}"));
        self.views.push(format!("{{\"buffer\":0,\"byteOffset\":{offset},\"byteLength\":{}{target}}}", bytes.len()));
        self.views.len() - 1
    }

    /// The `bufferViews` array's contents.
    pub(crate) fn views_json(&self) -> String {
        self.views.join(",")
    }

    /// The buffer's `byteLength` (padded to 4 bytes).
    pub(crate) fn bin_len(&self) -> usize {
        self.bin.len().div_ceil(4) * 4
    }

    /// The `.glb`: header, the JSON chunk (`json`, space-padded), the BIN chunk.
    pub(crate) fn finish(mut self, json: String) -> Vec<u8> {
        let mut json = json.into_bytes();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + self.bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        out
    }
}

/// An RGBA8 map's colour as a JPEG (alpha is 255 everywhere): the fur's
/// noise took 3.1 MB as PNG (albedo and normals), 0.7 MB as JPEG at a
/// quality where the renders show no difference.
fn jpeg(size: u32, rgba: &[u8]) -> Result<Vec<u8>, DogError> {
    use image::ImageEncoder;
    let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|t| [t[0], t[1], t[2]]).collect();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, JPEG_QUALITY)
        .write_image(&rgb, size, size, image::ExtendedColorType::Rgb8)
        .map_err(|e| DogError::Coat { problem: e.to_string() })?;
    Ok(out)
}

/// The coat's JPEG quality (1–100).
const JPEG_QUALITY: u8 = 90;

/// One RGBA8 map as a PNG (best compression: the file is written once and
/// shipped in the binary).
fn png(size: u32, rgba: &[u8]) -> Result<Vec<u8>, DogError> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(rgba, size, size, image::ExtendedColorType::Rgba8)
    .map_err(|e| DogError::Coat { problem: e.to_string() })?;
    Ok(out)
}

fn check_mesh(skel: &SkeletonDesc, mesh: &DogMesh) -> Result<(), DogError> {
    let vertices = mesh.positions.len();
    for (attribute, count) in [
        ("normals", mesh.normals.len()),
        ("colours", mesh.colors.len()),
        ("joint sets", mesh.joints.len()),
        ("weight sets", mesh.weights.len()),
    ] {
        if count != vertices {
            return Err(DogError::AttributeCount { attribute, count, vertices });
        }
    }
    for (attribute, count) in [("texture coordinates", mesh.uvs.len()), ("tangents", mesh.tangents.len())] {
        if count != 0 && count != vertices {
            return Err(DogError::AttributeCount { attribute, count, vertices });
        }
    }
    if let Some(coat) = &mesh.coat {
        let texels = coat.size as usize * coat.size as usize * 4;
        if mesh.uvs.is_empty() || mesh.tangents.is_empty() {
            return Err(DogError::Coat { problem: "the coat's maps need texture coordinates and tangents".into() });
        }
        if coat.size == 0 || [&coat.albedo, &coat.normal, &coat.roughness].iter().any(|m| m.len() != texels) {
            return Err(DogError::Coat {
                problem: format!("every map must hold {} × {} RGBA texels", coat.size, coat.size),
            });
        }
    }
    let indices = mesh.indices.len();
    if indices == 0 || !indices.is_multiple_of(3) || mesh.indices.iter().any(|&i| i as usize >= vertices) {
        return Err(DogError::Indices { indices, vertices });
    }
    let joints = skel.names.len();
    if let Some(&joint) = mesh.joints.iter().flatten().find(|&&j| j as usize >= joints) {
        return Err(DogError::JointIndex { joint, joints });
    }
    Ok(())
}
