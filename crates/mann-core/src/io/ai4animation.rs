//! The original AI4Animation TensorFlow trainer's `trained/` folder: one raw
//! little-endian float32 file per tensor, row-major, weights `[out][in]`:
//! `Xmean Xstd Ymean Ystd`, gating `wc{0,1,2}_{w,b}`, experts
//! `cp{0,1,2}_{a,b}{e}` (`a` weights, `b` biases, `e` the expert index).
//! The files carry no shapes: they are inferred from the file sizes.

use std::path::Path;

use super::{f32_from_le, read_file};
use crate::{MannConfig, MannParameters, ModelError, PAPER_GATING_INDICES};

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
    let (inputs, outputs) = (x_mean.len(), y_mean.len());
    let wc0_b = read_tensor(dir, "wc0_b")?;
    let gating_hidden = wc0_b.len();
    let wc0_w = read_tensor(dir, "wc0_w")?;
    let gating_inputs = divide(dir, "wc0_w", wc0_w.len(), gating_hidden, "rows (wc0_b has that many values)")?;
    let cp0_a0 = read_tensor(dir, "cp0_a0")?;
    let hidden = divide(dir, "cp0_a0", cp0_a0.len(), inputs, "columns (Xmean has that many values)")?;

    let gating_indices = match gating_indices {
        Some(ix) => ix.to_vec(),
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
    let config = MannConfig { inputs, outputs, hidden, experts, gating_hidden, gating_indices };
    config.validate().map_err(|e| e.at(dir))?;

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
