//! The project's model file: safetensors with the sizes, gating indices,
//! feature schema, joint names and training provenance in its metadata.
//! Expert weights may be stored as F16 to halve the file; everything else is
//! F32. See `docs/formats.md`.

use std::collections::HashMap;
use std::path::Path;

use half::f16;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use super::{MAX_MODEL_BYTES, read_file, write_atomically};
use crate::{MannConfig, MannParameters, ModelError, ModelInfo, ModelKind, Precision};

/// Version of the metadata layout; bumped on incompatible changes.
pub const FORMAT_VERSION: u32 = 1;

fn meta_err(path: &Path, key: &str, message: impl Into<String>) -> ModelError {
    ModelError::Metadata { path: path.to_path_buf(), key: key.into(), message: message.into() }
}

/// Writes `params`, with expert weights in `precision`, atomically.
pub fn save_safetensors(params: &MannParameters, path: &Path, precision: Precision) -> Result<(), ModelError> {
    params.validate().map_err(|e| e.at(path))?;
    let c = &params.config;
    let json = |v: serde_json::Value| v.to_string();
    let mut meta = HashMap::new();
    meta.insert("format".to_string(), "mann".to_string());
    meta.insert("format_version".to_string(), FORMAT_VERSION.to_string());
    meta.insert("model".to_string(), c.kind.to_string());
    meta.insert("experts".to_string(), c.experts.to_string());
    meta.insert("hidden".to_string(), c.hidden.to_string());
    meta.insert("inputs".to_string(), c.inputs.to_string());
    meta.insert("outputs".to_string(), c.outputs.to_string());
    if c.kind == ModelKind::Mann {
        meta.insert("gating_hidden".to_string(), c.gating_hidden.to_string());
        meta.insert("gating_indices".to_string(), json(serde_json::json!(c.gating_indices)));
    }
    meta.insert("schema".to_string(), params.info.schema.clone());
    meta.insert("joint_names".to_string(), json(serde_json::json!(params.info.joint_names)));
    meta.insert("provenance".to_string(), json(serde_json::Value::Object(params.info.provenance.clone())));
    meta.insert("expert_precision".to_string(), precision.to_string());

    let tensors = params.tensors();
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|t| {
            if precision == Precision::F16 && t.name.ends_with(".weight") && t.name.starts_with("experts.") {
                t.data.iter().flat_map(|&v| f16::from_f32(v).to_le_bytes()).collect()
            } else {
                t.data.iter().flat_map(|v| v.to_le_bytes()).collect()
            }
        })
        .collect();
    let mut views = Vec::with_capacity(tensors.len());
    for (t, b) in tensors.iter().zip(&bytes) {
        let dtype = if b.len() == t.data.len() * 2 { Dtype::F16 } else { Dtype::F32 };
        let view = TensorView::new(dtype, t.shape.clone(), b).map_err(|e| ModelError::Format {
            path: path.to_path_buf(),
            message: format!("tensor `{}`: {e}", t.name),
        })?;
        views.push((t.name.clone(), view));
    }
    let out = safetensors::serialize(views, Some(meta))
        .map_err(|e| ModelError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    write_atomically(path, &out)
}

/// Reads a model file, checking the metadata and every tensor's name, dtype,
/// shape and values.
pub fn load_safetensors(path: &Path) -> Result<MannParameters, ModelError> {
    load_safetensors_from_bytes(&read_file(path)?, path)
}

/// A model file already in memory (a model built into a binary), with the
/// same checks as [`load_safetensors`]; `name` stands for the path in errors
/// (e.g. `built-in model`).
pub fn load_safetensors_from_bytes(bytes: &[u8], name: &Path) -> Result<MannParameters, ModelError> {
    let path = name;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(ModelError::Format {
            path: path.to_path_buf(),
            message: format!("larger than {MAX_MODEL_BYTES} bytes, the most a model file may have"),
        });
    }
    let st = SafeTensors::deserialize(bytes).map_err(|e| ModelError::Format {
        path: path.to_path_buf(),
        message: format!("not a readable safetensors file ({e})"),
    })?;
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| ModelError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let empty = HashMap::new();
    let meta = header.metadata().as_ref().unwrap_or(&empty);
    let get = |key: &str| meta.get(key).ok_or_else(|| meta_err(path, key, "missing"));
    if get("format")? != "mann" {
        return Err(meta_err(path, "format", "is not `mann`: not a MANN model file"));
    }
    let version: u32 = get("format_version")?.parse().map_err(|_| meta_err(path, "format_version", "not a number"))?;
    if version != FORMAT_VERSION {
        return Err(meta_err(
            path,
            "format_version",
            format!("{version} is not supported (this build reads {FORMAT_VERSION})"),
        ));
    }
    let size = |key: &str| -> Result<usize, ModelError> {
        get(key)?.parse().map_err(|_| meta_err(path, key, "not a non-negative integer"))
    };
    let parse_json = |key: &str| -> Result<serde_json::Value, ModelError> {
        serde_json::from_str(get(key)?).map_err(|e| meta_err(path, key, format!("not valid JSON ({e})")))
    };
    // Files written before PFNN existed have no `model`: they are MANNs.
    let kind: ModelKind = match meta.get("model") {
        None => ModelKind::Mann,
        Some(k) => k.parse().map_err(|e: String| meta_err(path, "model", e))?,
    };
    let (gating_hidden, gating_indices) = match kind {
        ModelKind::Mann => {
            let indices: Vec<usize> = serde_json::from_value(parse_json("gating_indices")?)
                .map_err(|_| meta_err(path, "gating_indices", "not a list of indices"))?;
            (size("gating_hidden")?, indices)
        }
        ModelKind::Pfnn => {
            if let Some(key) = ["gating_hidden", "gating_indices"].into_iter().find(|k| meta.contains_key(*k)) {
                return Err(meta_err(path, key, "present in a PFNN file (a PFNN has no gating network)"));
            }
            (0, vec![])
        }
    };
    let config = MannConfig {
        inputs: size("inputs")?,
        outputs: size("outputs")?,
        hidden: size("hidden")?,
        experts: size("experts")?,
        gating_hidden,
        gating_indices,
        kind,
    };
    config.validate().map_err(|e| meta_err(path, "sizes", e.to_string()))?;
    // The sizes come from text in the file: check them against the tensors
    // actually present before anything of that size is allocated.
    check_shapes(path, &st, &config)?;
    let joint_names: Vec<String> = serde_json::from_value(parse_json("joint_names")?)
        .map_err(|_| meta_err(path, "joint_names", "not a list of names"))?;
    let provenance = match parse_json("provenance")? {
        serde_json::Value::Object(m) => m,
        _ => return Err(meta_err(path, "provenance", "not a JSON object")),
    };

    let mut params = MannParameters::zeros(config);
    params.info = ModelInfo { schema: get("schema")?.clone(), joint_names, provenance };
    // `check_shapes` has already found every tensor with its shape and a
    // supported dtype, and no others: only the values are left to read.
    for (name, _) in expected_shapes(&params.config) {
        let view = st
            .tensor(&name)
            .map_err(|_| ModelError::MissingTensor { path: path.to_path_buf(), tensor: name.clone() })?;
        let values: Vec<f32> = match view.dtype() {
            Dtype::F16 => view.data().chunks_exact(2).map(|b| f16::from_le_bytes([b[0], b[1]]).to_f32()).collect(),
            _ => view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
        };
        *tensor_mut(&mut params, &name) = values;
    }
    params.validate().map_err(|e| e.at(path))?;
    Ok(params)
}

/// Name and shape of every tensor a model of `c` has, in the order of
/// `MannParameters::tensors`, computed without allocating the tensors.
fn expected_shapes(c: &MannConfig) -> Vec<(String, Vec<usize>)> {
    let (i, h, o, g, gh, k) = (c.inputs, c.hidden, c.outputs, c.gating_inputs(), c.gating_hidden, c.experts);
    let gating = if c.kind == ModelKind::Mann { vec![(g, gh), (gh, gh), (gh, k)] } else { vec![] };
    let mut t = vec![
        ("x_mean".to_string(), vec![i]),
        ("x_std".to_string(), vec![i]),
        ("y_mean".to_string(), vec![o]),
        ("y_std".to_string(), vec![o]),
    ];
    for (l, (inp, out)) in gating.into_iter().enumerate() {
        t.push((format!("gating.{l}.weight"), vec![out, inp]));
        t.push((format!("gating.{l}.bias"), vec![out]));
    }
    for (l, (inp, out)) in [(i, h), (h, h), (h, o)].into_iter().enumerate() {
        t.push((format!("experts.{l}.weight"), vec![k, out, inp]));
        t.push((format!("experts.{l}.bias"), vec![k, out]));
    }
    t
}

/// Every tensor the metadata sizes imply is present with that shape and a
/// supported dtype: then the sizes are bounded by the file's own length.
fn check_shapes(path: &Path, st: &SafeTensors<'_>, config: &MannConfig) -> Result<(), ModelError> {
    let expected = expected_shapes(config);
    if let Some(name) = st.names().into_iter().find(|n| !expected.iter().any(|(e, _)| e == *n)) {
        return Err(ModelError::Format { path: path.to_path_buf(), message: format!("unexpected tensor `{name}`") });
    }
    for (name, shape) in expected {
        let view = st
            .tensor(&name)
            .map_err(|_| ModelError::MissingTensor { path: path.to_path_buf(), tensor: name.clone() })?;
        if view.shape() != shape.as_slice() {
            return Err(ModelError::Shape {
                path: path.to_path_buf(),
                tensor: name,
                expected: shape,
                found: view.shape().to_vec(),
            });
        }
        let f16_allowed = name.starts_with("experts.") && name.ends_with(".weight");
        match view.dtype() {
            Dtype::F32 => {}
            Dtype::F16 if f16_allowed => {}
            other => {
                let want = if f16_allowed { "F32 or F16" } else { "F32" };
                return Err(ModelError::Format {
                    path: path.to_path_buf(),
                    message: format!("tensor `{name}` has dtype {other:?}; expected {want}"),
                });
            }
        }
    }
    Ok(())
}

fn tensor_mut<'a>(p: &'a mut MannParameters, name: &str) -> &'a mut Vec<f32> {
    match name {
        "x_mean" => &mut p.x_mean,
        "x_std" => &mut p.x_std,
        "y_mean" => &mut p.y_mean,
        "y_std" => &mut p.y_std,
        _ => {
            // Names come from `MannParameters::tensors`: `{gating,experts}.{0,1,2}.{weight,bias}`.
            let mut parts = name.split('.');
            let (group, layer, kind) = (parts.next(), parts.next(), parts.next());
            let l: usize = layer.and_then(|l| l.parse().ok()).unwrap_or(0).min(2);
            match (group, kind) {
                (Some("gating"), Some("weight")) => &mut p.gating[l].weight,
                (Some("gating"), _) => &mut p.gating[l].bias,
                (_, Some("weight")) => &mut p.experts[l].weight,
                _ => &mut p.experts[l].bias,
            }
        }
    }
}
