//! The original AI4Animation TensorFlow trainer's `trained/` folder: one raw
//! little-endian float32 file per tensor, row-major, weights `[out][in]`:
//! `Xmean Xstd Ymean Ystd`, gating `wc{0,1,2}_{w,b}`, experts
//! `cp{0,1,2}_{a,b}{e}` (`a` weights, `b` biases, `e` the expert index).
//! The files carry no shapes: they are inferred from the file sizes.

use std::path::Path;

use super::{MAX_MODEL_BYTES, f32_from_le, read_file};
use crate::{MannConfig, MannParameters, ModelError, ModelKind, PAPER_GATING_INDICES};

/// Files that every folder must contain (besides the per-expert files).
pub const AI4ANIMATION_REQUIRED_FILES: [&str; 10] =
    ["Xmean", "Xstd", "Ymean", "Ystd", "wc0_w", "wc0_b", "wc1_w", "wc1_b", "wc2_w", "wc2_b"];

fn read_tensor(dir: &Path, name: &str) -> Result<Vec<f32>, ModelError> {
    let path = dir.join(format!("{name}.bin"));
    if !path.is_file() {
        return Err(ModelError::MissingTensor { path: dir.to_path_buf(), tensor: format!("{name}.bin") });
    }
    let bytes = read_file(&path)?;
    f32_from_le(&path, &bytes)
}

fn divide(dir: &Path, name: &str, len: usize, by: usize, what: &str) -> Result<usize, ModelError> {
    if by == 0 || !len.is_multiple_of(by) || len == 0 {
        return Err(ModelError::Format {
            path: dir.join(format!("{name}.bin")),
            message: format!("{len} values cannot be a matrix with {by} {what}"),
        });
    }
    Ok(len / by)
}

/// Reads a parameter folder. `gating_indices` says which normalised input
/// dimensions feed the gating network; the files do not record it, so the
/// paper's 19 are used when the gating network has 19 inputs and none are given.
pub fn load_ai4animation(dir: &Path, gating_indices: Option<&[usize]>) -> Result<MannParameters, ModelError> {
    if !dir.is_dir() {
        return Err(ModelError::Format { path: dir.to_path_buf(), message: "is not a folder".into() });
    }
    let x_mean = read_tensor(dir, "Xmean")?;
    let x_std = read_tensor(dir, "Xstd")?;
    let y_mean = read_tensor(dir, "Ymean")?;
    let y_std = read_tensor(dir, "Ystd")?;
    let experts = (0..).take_while(|e| dir.join(format!("cp0_a{e}.bin")).is_file()).count();
    if experts == 0 {
        return Err(ModelError::MissingTensor { path: dir.to_path_buf(), tensor: "cp0_a0.bin".into() });
    }
    // Every file is read whole: bound them together before reading the big ones.
    let mut names: Vec<String> = AI4ANIMATION_REQUIRED_FILES.iter().map(|n| n.to_string()).collect();
    for l in 0..3 {
        for e in 0..experts {
            names.extend([format!("cp{l}_a{e}"), format!("cp{l}_b{e}")]);
        }
    }
    let total: u64 =
        names.iter().filter_map(|n| std::fs::metadata(dir.join(format!("{n}.bin"))).ok()).map(|m| m.len()).sum();
    if total > MAX_MODEL_BYTES {
        return Err(ModelError::Format {
            path: dir.to_path_buf(),
            message: format!(
                "its {experts} experts' files hold {total} bytes, more than the {MAX_MODEL_BYTES} a model may have"
            ),
        });
    }
    let (inputs, outputs) = (x_mean.len(), y_mean.len());
    let wc0_b = read_tensor(dir, "wc0_b")?;
    let gating_hidden = wc0_b.len();
    let wc0_w = read_tensor(dir, "wc0_w")?;
    let gating_inputs = divide(dir, "wc0_w", wc0_w.len(), gating_hidden, "rows (wc0_b has that many values)")?;
    let cp0_a0 = read_tensor(dir, "cp0_a0")?;
    let hidden = divide(dir, "cp0_a0", cp0_a0.len(), inputs, "columns (Xmean has that many values)")?;

    let shapes = read_shapes(dir)?;
    let gating_indices = match gating_indices {
        Some(ix) => ix.to_vec(),
        None if let Some(ix) = shapes.as_ref().and_then(|s| s.gating_indices.clone()) => {
            if ix.len() != gating_inputs {
                return Err(ModelError::Format {
                    path: dir.join("shapes.json"),
                    message: format!("`gating_indices` lists {} inputs but wc0_w.bin has {gating_inputs}", ix.len()),
                });
            }
            ix
        }
        None if gating_inputs == PAPER_GATING_INDICES.len() => PAPER_GATING_INDICES.to_vec(),
        None => {
            return Err(ModelError::Format {
                path: dir.to_path_buf(),
                message: format!(
                    "the gating network has {gating_inputs} inputs, not the paper's 19: \
                     say which input dimensions feed it (--gating-indices)"
                ),
            });
        }
    };
    if gating_indices.len() != gating_inputs {
        return Err(ModelError::Format {
            path: dir.join("wc0_w.bin"),
            message: format!(
                "{} gating indices given but the gating network has {gating_inputs} inputs",
                gating_indices.len()
            ),
        });
    }
    let config = MannConfig { inputs, outputs, hidden, experts, gating_hidden, gating_indices, kind: ModelKind::Mann };
    config.validate().map_err(|e| e.at(dir))?;
    if let Some(shapes) = &shapes {
        shapes.check(&dir.join("shapes.json"), &config)?;
    }

    let mut p = MannParameters::zeros(config);
    p.x_mean = x_mean;
    p.x_std = x_std;
    p.y_mean = y_mean;
    p.y_std = y_std;
    p.gating[0].weight = wc0_w;
    p.gating[0].bias = wc0_b;
    for l in 1..3 {
        p.gating[l].weight = read_tensor(dir, &format!("wc{l}_w"))?;
        p.gating[l].bias = read_tensor(dir, &format!("wc{l}_b"))?;
    }
    let mut first = Some(cp0_a0);
    for (l, layer) in p.experts.iter_mut().enumerate() {
        let (wlen, blen) = (layer.inputs * layer.outputs, layer.outputs);
        for e in 0..experts {
            let w = match (l, e, first.take()) {
                (0, 0, Some(w)) => w,
                _ => read_tensor(dir, &format!("cp{l}_a{e}"))?,
            };
            let b = read_tensor(dir, &format!("cp{l}_b{e}"))?;
            for (name, data, want) in [(format!("cp{l}_a{e}"), &w, wlen), (format!("cp{l}_b{e}"), &b, blen)] {
                if data.len() != want {
                    let shape = if want == wlen { vec![layer.outputs, layer.inputs] } else { vec![layer.outputs, 1] };
                    return Err(ModelError::Shape {
                        path: dir.join(format!("{name}.bin")),
                        tensor: name,
                        expected: shape,
                        found: vec![data.len()],
                    });
                }
            }
            layer.weight[e * wlen..(e + 1) * wlen].copy_from_slice(&w);
            layer.bias[e * blen..(e + 1) * blen].copy_from_slice(&b);
        }
    }
    p.info.schema = "mann-2018".into();
    p.info.provenance.insert("imported_from".into(), "ai4animation".into());
    p.info.provenance.insert("source".into(), dir.display().to_string().into());
    // Name which file is wrong rather than the folder where possible.
    p.validate().map_err(|e| e.at(dir))?;
    Ok(p)
}

/// The optional `shapes.json` beside the tensors (written by the reference
/// exporter): the sizes it states must be the ones the files imply.
#[derive(serde::Deserialize)]
struct Shapes {
    experts: Option<usize>,
    hidden: Option<usize>,
    gating_hidden: Option<usize>,
    inputs: Option<usize>,
    outputs: Option<usize>,
    gating_indices: Option<Vec<usize>>,
    dtype: Option<String>,
}

fn read_shapes(dir: &Path) -> Result<Option<Shapes>, ModelError> {
    let path = dir.join("shapes.json");
    if !path.exists() {
        return Ok(None);
    }
    let bytes = read_file(&path)?;
    serde_json::from_slice(&bytes)
        .map(Some)
        .map_err(|e| ModelError::Format { path, message: format!("not a shapes file ({e})") })
}

impl Shapes {
    fn check(&self, path: &Path, c: &MannConfig) -> Result<(), ModelError> {
        let pairs = [
            ("experts", self.experts, c.experts, "cp0_a{e}.bin files"),
            ("hidden", self.hidden, c.hidden, "cp0_a0.bin"),
            ("gating_hidden", self.gating_hidden, c.gating_hidden, "wc0_b.bin"),
            ("inputs", self.inputs, c.inputs, "Xmean.bin"),
            ("outputs", self.outputs, c.outputs, "Ymean.bin"),
        ];
        for (key, stated, found, from) in pairs {
            if let Some(stated) = stated
                && stated != found
            {
                return Err(ModelError::Format {
                    path: path.to_path_buf(),
                    message: format!("`{key}` is {stated} but {from} imply {found}"),
                });
            }
        }
        if let Some(ix) = &self.gating_indices
            && ix != &c.gating_indices
        {
            return Err(ModelError::Format {
                path: path.to_path_buf(),
                message: "`gating_indices` differ from the ones given".into(),
            });
        }
        if let Some(d) = &self.dtype
            && !d.starts_with("float32 little-endian")
        {
            return Err(ModelError::Format {
                path: path.to_path_buf(),
                message: format!("`dtype` is {d:?}; only \"float32 little-endian\" files are read"),
            });
        }
        Ok(())
    }
}
