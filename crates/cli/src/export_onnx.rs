//! `mann export-onnx`: a MANN or PFNN model as one standard ONNX graph, for
//! game engines and other runtimes (Unity Inference Engine/Sentis, Unreal
//! NNE, onnxruntime, onnxruntime-web).
//!
//! The graph computes exactly what `mann predict` computes, standard
//! operators only:
//!
//! * `input` `[batch, R]` (R = 480 for a MANN, 481 for a PFNN: the phase
//!   last, raw), normalised as mann-core does: `(x − mean) · (1 / std)`, a
//!   standard deviation of exactly 0 counting as 1;
//! * MANN: the gating inputs picked from the normalised row (`Gather`), the
//!   gating network (Gemm, Elu, Gemm, Elu, Gemm, Softmax) → `gating`
//!   `[batch, K]`; PFNN: the cubic Catmull-Rom coefficients of the phase
//!   (Floor, arithmetic, `GatherElements`) → `gating` `[batch, 4]`;
//! * three expert layers, each `Σₖ αₖ(Wₖ x + bₖ)`: one Gemm against the K
//!   experts stacked as a `(K·out) × in` matrix, then the blend as a batched
//!   MatMul of `[batch, 1, K]` by `[batch, K, out]` (mann-core's own
//!   formulation), ELU after the first two;
//! * `output` `[batch, O]`, de-normalised (`y · std + mean`).
//!
//! The feature layout (which index is which trajectory sample, joint and
//! action) travels in `metadata_props` as JSON (`mann.layout`, described in
//! docs/interop.md). The file is checked in full before it is written, and
//! written atomically (a temporary file in the same folder, then a rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use mann_core::{MannParameters, ModelKind, PFNN_CONTROL_POINTS, Precision};
use prost::Message;

use crate::model::GatingIndexArgs;

/// The ONNX messages, compiled by build.rs from third_party/onnx/onnx.proto.
#[allow(clippy::all, clippy::pedantic, missing_docs)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/onnx.rs"));
}

use pb::attribute_proto::AttributeType;
use pb::tensor_proto::DataType;

/// The default opset: Unity's Sentis reads ONNX opsets 7 to 15 (newer
/// Inference Engine releases up to 25), Unreal NNE runs ONNX Runtime, which
/// reads every opset from 7 on (see docs/interop.md).
pub const DEFAULT_OPSET: i64 = 15;
/// Newest opset written: every operator the graph uses keeps its meaning up
/// to here, and the IR version it needs (10) is read by onnxruntime 1.20 on.
pub const MAX_OPSET: i64 = 22;

/// Names of the graph's inputs and outputs.
pub const INPUT_NAME: &str = "input";
pub const OUTPUT_NAME: &str = "output";
pub const GATING_NAME: &str = "gating";
/// Version of the `mann.layout` metadata's form.
pub const LAYOUT_FORMAT: &str = "mann-onnx-layout/1";

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Model file (.safetensors) or AI4Animation parameter folder [default: $MANN_MODEL, else the built-in dog model].
    pub model: Option<PathBuf>,
    /// Output ONNX file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// ONNX opset to write (a MANN needs at least 7, a PFNN 11; at most 22).
    #[arg(long, default_value_t = DEFAULT_OPSET)]
    pub opset: i64,
    /// Storage of the expert weights: f32, or f16 (half the file; a Cast to float32 in the graph).
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    #[command(flatten)]
    pub gating: GatingIndexArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    check_output_path(&a.output)?;
    let source = crate::assets::model_source(a.model.as_deref());
    let options = mann_core::io::LoadOptions { gating_indices: a.gating.gating_indices.clone() };
    let params = mann_builtin::load_model_with(&source, &options)?;
    let model = build_model(&params, a.opset, a.precision).with_context(|| format!("cannot export {source}"))?;
    let bytes = model.encode_to_vec();
    write_atomically(&a.output, &bytes)?;
    let c = &params.config;
    tracing::info!(
        "wrote {} ({} {} → {}, {} experts, opset {}, {} weights, {:.1} MB)",
        a.output.display(),
        c.kind,
        c.row_inputs(),
        c.outputs,
        c.experts,
        a.opset,
        a.precision,
        bytes.len() as f64 * 1e-6
    );
    Ok(())
}

/// The lowest opset whose operators the graph of a `kind` model needs:
/// Gemm, Add and Mul with broadcasting (7); a PFNN's GatherElements (11).
pub fn min_opset(kind: ModelKind) -> i64 {
    match kind {
        ModelKind::Mann => 7,
        ModelKind::Pfnn => 11,
    }
}

/// The ONNX IR version for an opset (onnx's versioning table), at least 4
/// so that initializers need not be listed as graph inputs.
fn ir_version(opset: i64) -> i64 {
    match opset {
        ..=9 => 4,
        10 => 5,
        11 => 6,
        12..=14 => 7,
        15..=18 => 8,
        19..=20 => 9,
        _ => 10,
    }
}

/// A clear error for an output path that cannot be written, before any work.
fn check_output_path(path: &Path) -> anyhow::Result<()> {
    if path.as_os_str().is_empty() {
        bail!("the output path is empty");
    }
    if path.is_dir() {
        bail!("{}: is a folder, expected an .onnx file name", path.display());
    }
    let dir = parent_dir(path);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => bail!("{}: cannot write here: {} is not a folder", path.display(), dir.display()),
        Err(e) => bail!("{}: cannot write here: {}: {e}", path.display(), dir.display()),
    }
    Ok(())
}

fn parent_dir(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Writes a temporary file beside `path`, then renames it over `path`; on
/// any failure the temporary file is removed and `path` left as it was.
fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = parent_dir(path).join(format!(".{name}.tmp-{}", std::process::id()));
    let written = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("{}: cannot write", path.display()));
    }
    Ok(())
}

/// Whether the model follows the `mann-2018` feature schema, checked: a
/// model that names it must have its sizes and joints; one that names
/// another schema cannot be described; one that names none is taken as
/// `mann-2018` when its sizes fit, else exported without a feature layout.
fn follows_mann_2018(params: &MannParameters) -> anyhow::Result<bool> {
    use motion::features::{INPUT_DIM, OUTPUT_DIM, SCHEMA};
    let c = &params.config;
    let outputs = OUTPUT_DIM + usize::from(c.kind == ModelKind::Pfnn);
    let fits = c.inputs == INPUT_DIM && c.outputs == outputs;
    let schema = params.info.schema.as_str();
    if !schema.is_empty() && schema != SCHEMA {
        bail!(
            "the model's feature schema is `{schema}`; only `{SCHEMA}` (or none) can be described in the ONNX metadata"
        );
    }
    let joints = &params.info.joint_names;
    let joints_fit = joints.is_empty() || joints.iter().map(String::as_str).eq(motion::MANN_JOINTS.iter().copied());
    if schema == SCHEMA && !fits {
        bail!(
            "mismatched schema: the model says `{SCHEMA}`, which has {INPUT_DIM} inputs and {outputs} outputs for a {}, but it has {} and {}",
            c.kind.describe(),
            c.inputs,
            c.outputs
        );
    }
    if fits && !joints_fit {
        bail!(
            "mismatched schema: the model's joints {joints:?} are not the 27 MANN joints of `{SCHEMA}` in network order"
        );
    }
    Ok(fits)
}

/// The `mann.layout` metadata: sizes, names of the inputs and outputs and,
/// for a `mann-2018` model, what every index holds.
pub fn layout_json(params: &MannParameters, mann_2018: bool) -> serde_json::Value {
    use motion::features as f;
    let c = &params.config;
    let pfnn = c.kind == ModelKind::Pfnn;
    let names = |v: Vec<f::FeatureName>| v.iter().map(ToString::to_string).collect::<Vec<_>>();
    let mut input_features = mann_2018.then(|| names(f::input_names()));
    let mut output_features = mann_2018.then(|| names(f::output_names()));
    if pfnn {
        input_features.iter_mut().for_each(|v| v.push("phase".into()));
        output_features.iter_mut().for_each(|v| v.push("phase_increment".into()));
    }
    let layout = mann_2018.then(|| {
        serde_json::json!({
            "fps": motion::MANN_FPS,
            "trajectory": {
                "samples": f::TRAJECTORY_SAMPLES,
                "sample_step_frames": f::SAMPLE_STEP,
                "current_sample": f::CURRENT_SAMPLE,
                "input_offset": 0,
                "input_values_per_sample": 13,
                "input_values": ["position.x", "position.z", "direction.x", "direction.z", "velocity.x", "velocity.z",
                    "speed", "idle", "move", "jump", "sit", "stand", "lie"],
                "output_offset": 0,
                "output_first_sample": f::CURRENT_SAMPLE,
                "output_samples": f::FUTURE_SAMPLES,
                "output_values_per_sample": 6,
                "output_values": ["position.x", "position.z", "direction.x", "direction.z", "velocity.x", "velocity.z"],
            },
            "joints": {
                "names": motion::MANN_JOINTS,
                "input_offset": f::TRAJECTORY_SAMPLES * 13,
                "output_offset": f::FUTURE_SAMPLES * 6,
                "values_per_joint": 12,
                "values": ["position.x", "position.y", "position.z", "forward.x", "forward.y", "forward.z",
                    "up.x", "up.y", "up.z", "velocity.x", "velocity.y", "velocity.z"],
            },
            "root_update": {
                "output_offset": f::FUTURE_SAMPLES * 6 + f::JOINTS * 12,
                "values": ["dx_mps", "dyaw_deg_per_s", "dz_mps"],
            },
            "units": "metres, m/s, degrees; root frame x right, y up, z forward (docs/features.md)",
        })
    });
    serde_json::json!({
        "format": LAYOUT_FORMAT,
        "schema": if mann_2018 { Some(f::SCHEMA) } else { None },
        "model": c.kind.name(),
        "input": {
            "name": INPUT_NAME,
            "size": c.row_inputs(),
            "features": input_features,
            "phase_index": pfnn.then_some(c.inputs),
        },
        "output": {
            "name": OUTPUT_NAME,
            "size": c.outputs,
            "features": output_features,
            "phase_increment_index": pfnn.then_some(c.outputs - 1),
        },
        "gating": {
            "name": GATING_NAME,
            "size": c.experts,
            "meaning": if pfnn {
                "Catmull-Rom coefficients of the 4 control points at the phase (sum 1, some negative)"
            } else {
                "softmax gating weights of the experts (sum 1)"
            },
            "gating_indices": c.gating_indices,
        },
        "layout": layout,
        "normalisation": "inside the graph: feed the raw feature row, read the raw output row",
    })
}

/// The whole ONNX model of `params` at `opset`, checked first: the opset
/// against what the graph needs, the schema against the sizes.
pub fn build_model(params: &MannParameters, opset: i64, precision: Precision) -> anyhow::Result<pb::ModelProto> {
    params.validate()?;
    let c = &params.config;
    let min = min_opset(c.kind);
    if opset < min {
        bail!(
            "opset {opset} is too old for this graph: a {} needs opset {min} or newer ({})",
            c.kind.describe(),
            if c.kind == ModelKind::Pfnn { "GatherElements" } else { "Gemm and broadcasting Add/Mul" }
        );
    }
    if opset > MAX_OPSET {
        bail!("opset {opset} is newer than the newest this exporter writes, {MAX_OPSET}");
    }
    let mann_2018 = follows_mann_2018(params)?;
    let graph = build_graph(params, precision)?;
    let layout = layout_json(params, mann_2018);
    let meta = |k: &str, v: String| pb::StringStringEntryProto { key: k.into(), value: v };
    let mut metadata_props = vec![
        meta("mann.layout", layout.to_string()),
        meta("mann.kind", c.kind.name().into()),
        meta("mann.schema", params.info.schema.clone()),
        meta("mann.weights", precision.to_string()),
    ];
    if !params.info.provenance.is_empty() {
        metadata_props
            .push(meta("mann.provenance", serde_json::Value::Object(params.info.provenance.clone()).to_string()));
    }
    Ok(pb::ModelProto {
        ir_version: ir_version(opset),
        opset_import: vec![pb::OperatorSetIdProto { domain: String::new(), version: opset }],
        producer_name: "mann".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        domain: "mann".into(),
        model_version: 1,
        doc_string: format!(
            "{}: input [batch, {}] raw features → output [batch, {}] raw outputs, gating [batch, {}]; layout in metadata `mann.layout`",
            c.kind.describe(),
            c.row_inputs(),
            c.outputs,
            c.experts
        ),
        graph: Some(graph),
        metadata_props,
    })
}

/// Nodes and initializers of the graph being built.
struct Builder {
    nodes: Vec<pb::NodeProto>,
    initializers: Vec<pb::TensorProto>,
}

fn dims(shape: &[usize]) -> Vec<i64> {
    shape.iter().map(|&d| d as i64).collect()
}

fn attr_int(name: &str, i: i64) -> pb::AttributeProto {
    pb::AttributeProto { name: name.into(), r#type: AttributeType::Int as i32, i, ..Default::default() }
}

fn attr_float(name: &str, f: f32) -> pb::AttributeProto {
    pb::AttributeProto { name: name.into(), r#type: AttributeType::Float as i32, f, ..Default::default() }
}

impl Builder {
    fn f32(&mut self, name: &str, shape: &[usize], data: &[f32]) -> String {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.initializers.push(pb::TensorProto {
            dims: dims(shape),
            data_type: DataType::Float as i32,
            name: name.into(),
            raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        });
        name.into()
    }

    /// A weight stored as float16 and cast to float32 in the graph.
    fn f16_as_f32(&mut self, name: &str, shape: &[usize], data: &[f32]) -> String {
        let stored = format!("{name}.f16");
        self.initializers.push(pb::TensorProto {
            dims: dims(shape),
            data_type: DataType::Float16 as i32,
            name: stored.clone(),
            raw_data: data.iter().flat_map(|&v| half::f16::from_f32(v).to_le_bytes()).collect(),
            ..Default::default()
        });
        self.node("Cast", &[&stored], name, vec![attr_int("to", DataType::Float as i64)])
    }

    fn i64(&mut self, name: &str, shape: &[usize], data: &[i64]) -> String {
        self.initializers.push(pb::TensorProto {
            dims: dims(shape),
            data_type: DataType::Int64 as i32,
            name: name.into(),
            raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        });
        name.into()
    }

    /// Adds a node of `op` with one output named `output` (also the node's name).
    fn node(&mut self, op: &str, inputs: &[&str], output: &str, attribute: Vec<pb::AttributeProto>) -> String {
        self.nodes.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            name: output.into(),
            op_type: op.into(),
            attribute,
            ..Default::default()
        });
        output.into()
    }

    /// `y = x Wᵀ + b` with `W` row-major `[outputs][inputs]` (the project's layout).
    fn dense(&mut self, x: &str, w: &str, b: &str, y: &str) -> String {
        self.node("Gemm", &[x, w, b], y, vec![attr_int("transB", 1)])
    }

    fn elu(&mut self, x: &str, y: &str) -> String {
        self.node("Elu", &[x], y, vec![attr_float("alpha", 1.0)])
    }
}

fn tensor_value(name: &str, elem: DataType, shape: &[pb::tensor_shape_proto::Dimension]) -> pb::ValueInfoProto {
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: elem as i32,
                shape: Some(pb::TensorShapeProto { dim: shape.to_vec() }),
            })),
            denotation: String::new(),
        }),
        doc_string: String::new(),
    }
}

fn batch_dim() -> pb::tensor_shape_proto::Dimension {
    pb::tensor_shape_proto::Dimension {
        value: Some(pb::tensor_shape_proto::dimension::Value::DimParam("batch".into())),
        denotation: String::new(),
    }
}

fn fixed_dim(n: usize) -> pb::tensor_shape_proto::Dimension {
    pb::tensor_shape_proto::Dimension {
        value: Some(pb::tensor_shape_proto::dimension::Value::DimValue(n as i64)),
        denotation: String::new(),
    }
}

/// mann-core's normaliser: a standard deviation of exactly 0 counts as 1;
/// the input is multiplied by the f32 reciprocal, as mann-core does.
fn std_or_one(std: &[f32]) -> Vec<f32> {
    std.iter().map(|&s| if s == 0.0 { 1.0 } else { s }).collect()
}

fn build_graph(p: &MannParameters, precision: Precision) -> anyhow::Result<pb::GraphProto> {
    let c = &p.config;
    let (i, o, k) = (c.inputs, c.outputs, c.experts);
    let mut b = Builder { nodes: vec![], initializers: vec![] };

    // Input normalisation; a PFNN's features are the row without its phase.
    let features = match c.kind {
        ModelKind::Mann => INPUT_NAME.to_string(),
        ModelKind::Pfnn => {
            let idx: Vec<i64> = (0..i as i64).collect();
            let idx = b.i64("features.indices", &[i], &idx);
            b.node("Gather", &[INPUT_NAME, &idx], "features", vec![attr_int("axis", 1)])
        }
    };
    let mean = b.f32("x_mean", &[i], &p.x_mean);
    let inv_std: Vec<f32> = std_or_one(&p.x_std).iter().map(|s| 1.0 / s).collect();
    let inv_std = b.f32("x_inv_std", &[i], &inv_std);
    let centred = b.node("Sub", &[&features, &mean], "x_centred", vec![]);
    let x = b.node("Mul", &[&centred, &inv_std], "x_norm", vec![]);

    match c.kind {
        ModelKind::Mann => gating_network(&mut b, p, &x),
        ModelKind::Pfnn => phase_coefficients(&mut b, i),
    }

    // The blend weights as [batch, 1, K] for the batched MatMul.
    let alpha_shape = b.i64("alpha.shape", &[3], &[-1, 1, k as i64]);
    let alpha = b.node("Reshape", &[GATING_NAME, &alpha_shape], "alpha", vec![]);
    let mut h = x;
    for (l, e) in p.experts.iter().enumerate() {
        let shape = [e.experts * e.outputs, e.inputs];
        let w = match precision {
            Precision::F32 => b.f32(&format!("experts.{l}.weight"), &shape, &e.weight),
            Precision::F16 => b.f16_as_f32(&format!("experts.{l}.weight"), &shape, &e.weight),
        };
        let bias = b.f32(&format!("experts.{l}.bias"), &[e.experts * e.outputs], &e.bias);
        let z = b.dense(&h, &w, &bias, &format!("experts.{l}.stack"));
        let zs = b.i64(&format!("experts.{l}.stack_shape"), &[3], &[-1, k as i64, e.outputs as i64]);
        let z = b.node("Reshape", &[&z, &zs], &format!("experts.{l}.stack3"), vec![]);
        let y = b.node("MatMul", &[&alpha, &z], &format!("experts.{l}.blend3"), vec![]);
        let ys = b.i64(&format!("experts.{l}.out_shape"), &[2], &[-1, e.outputs as i64]);
        let y = b.node("Reshape", &[&y, &ys], &format!("experts.{l}.blend"), vec![]);
        h = if l < 2 { b.elu(&y, &format!("experts.{l}.elu")) } else { y };
    }

    // Output de-normalisation.
    let y_std = b.f32("y_std", &[o], &std_or_one(&p.y_std));
    let y_mean = b.f32("y_mean", &[o], &p.y_mean);
    let scaled = b.node("Mul", &[&h, &y_std], "y_scaled", vec![]);
    b.node("Add", &[&scaled, &y_mean], OUTPUT_NAME, vec![]);

    Ok(pb::GraphProto {
        node: b.nodes,
        name: format!("{}_{}", c.kind.name(), p.info.schema.replace('-', "_")),
        initializer: b.initializers,
        doc_string: String::new(),
        input: vec![tensor_value(INPUT_NAME, DataType::Float, &[batch_dim(), fixed_dim(c.row_inputs())])],
        output: vec![
            tensor_value(OUTPUT_NAME, DataType::Float, &[batch_dim(), fixed_dim(o)]),
            tensor_value(GATING_NAME, DataType::Float, &[batch_dim(), fixed_dim(k)]),
        ],
        value_info: vec![],
    })
}

/// The MANN's gating network over the chosen normalised inputs → `gating`.
fn gating_network(b: &mut Builder, p: &MannParameters, x_norm: &str) {
    let idx: Vec<i64> = p.config.gating_indices.iter().map(|&v| v as i64).collect();
    let idx = b.i64("gating.indices", &[idx.len()], &idx);
    let mut h = b.node("Gather", &[x_norm, &idx], "gating.input", vec![attr_int("axis", 1)]);
    for (l, d) in p.gating.iter().enumerate() {
        let w = b.f32(&format!("gating.{l}.weight"), &[d.outputs, d.inputs], &d.weight);
        let bias = b.f32(&format!("gating.{l}.bias"), &[d.outputs], &d.bias);
        let y = b.dense(&h, &w, &bias, &format!("gating.{l}.linear"));
        h = if l < 2 { b.elu(&y, &format!("gating.{l}.elu")) } else { y };
    }
    b.node("Softmax", &[&h], GATING_NAME, vec![attr_int("axis", 1)]);
}

/// A PFNN's blend: mann-core's `catmull_rom_weights` of the phase (input
/// column `phase_index`) → `gating`. With `s = (phase mod 1)·4`, `i = ⌊s⌋
/// mod 4`, `t = s − ⌊s⌋`, control point `(i + j) mod 4` gets basis `j`
/// (j = −1, 0, 1, 2); here column `d = (k − i) mod 4` of the four bases,
/// ordered (0, 1, 2, −1), is gathered for each control point k.
fn phase_coefficients(b: &mut Builder, phase_index: usize) {
    let n = PFNN_CONTROL_POINTS;
    let idx = b.i64("phase.index", &[1], &[phase_index as i64]);
    let phase = b.node("Gather", &[INPUT_NAME, &idx], "phase", vec![attr_int("axis", 1)]);
    let fl = b.node("Floor", &[&phase], "phase.floor", vec![]);
    let frac = b.node("Sub", &[&phase, &fl], "phase.frac", vec![]);
    let four = b.f32("const.4", &[1], &[n as f32]);
    let quarter = b.f32("const.0.25", &[1], &[1.0 / n as f32]);
    let s = b.node("Mul", &[&frac, &four], "phase.s", vec![]);
    let f = b.node("Floor", &[&s], "phase.s_floor", vec![]);
    let t = b.node("Sub", &[&s, &f], "phase.t", vec![]);
    // i = f mod 4 (f is 4 when rounding lifts s to 4: control point 0).
    let fq = b.node("Mul", &[&f, &quarter], "phase.f_quarter", vec![]);
    let fq = b.node("Floor", &[&fq], "phase.f_quarter_floor", vec![]);
    let f4 = b.node("Mul", &[&fq, &four], "phase.f_wrap", vec![]);
    let seg = b.node("Sub", &[&f, &f4], "phase.segment", vec![]);
    let t2 = b.node("Mul", &[&t, &t], "phase.t2", vec![]);
    let t3 = b.node("Mul", &[&t2, &t], "phase.t3", vec![]);
    let powers = b.node("Concat", &[&t, &t2, &t3], "phase.powers", vec![attr_int("axis", 1)]);
    // Columns: basis 0, 1, 2, −1 as polynomials in (t, t², t³) plus a constant.
    #[rustfmt::skip]
    let m = [
        0.0, 0.5, 0.0, -0.5, // t
        -2.5, 2.0, -0.5, 1.0, // t²
        1.5, -1.5, 0.5, -0.5, // t³
    ];
    let m = b.f32("phase.basis_matrix", &[3, n], &m);
    let c0 = b.f32("phase.basis_constant", &[n], &[1.0, 0.0, 0.0, 0.0]);
    let basis = b.node("MatMul", &[&powers, &m], "phase.basis_linear", vec![]);
    let basis = b.node("Add", &[&basis, &c0], "phase.basis", vec![]);
    // d = (k − i) mod 4, as (k + 4 − i) − 4·⌊(k + 4 − i) / 4⌋, exact in f32.
    let k4: Vec<f32> = (0..n).map(|k| (k + n) as f32).collect();
    let k4 = b.f32("phase.k_plus_4", &[1, n], &k4);
    let dk = b.node("Sub", &[&k4, &seg], "phase.dk", vec![]);
    let dq = b.node("Mul", &[&dk, &quarter], "phase.dk_quarter", vec![]);
    let dq = b.node("Floor", &[&dq], "phase.dk_quarter_floor", vec![]);
    let d4 = b.node("Mul", &[&dq, &four], "phase.dk_wrap", vec![]);
    let d = b.node("Sub", &[&dk, &d4], "phase.d", vec![]);
    let d = b.node("Cast", &[&d], "phase.d_index", vec![attr_int("to", DataType::Int64 as i64)]);
    b.node("GatherElements", &[&basis, &d], GATING_NAME, vec![attr_int("axis", 1)]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use mann_core::{MannConfig, catmull_rom_weights};

    #[test]
    fn opsets_below_the_graphs_needs_are_refused() {
        let p = MannParameters::random(MannConfig::pfnn(5, 3, 4), 1);
        let e = build_model(&p, 10, Precision::F32).unwrap_err().to_string();
        assert!(e.contains("opset 10") && e.contains("11") && e.contains("GatherElements"), "{e}");
        assert!(build_model(&p, 11, Precision::F32).is_ok());
        let e = build_model(&p, 23, Precision::F32).unwrap_err().to_string();
        assert!(e.contains("23") && e.contains("22"), "{e}");
        let m = MannParameters::random(MannConfig::paper_io(2, 8), 1);
        assert!(build_model(&m, 6, Precision::F32).is_err());
        assert_eq!(build_model(&m, 7, Precision::F32).unwrap().ir_version, 4);
        assert_eq!(build_model(&m, 15, Precision::F32).unwrap().ir_version, 8);
    }

    #[test]
    fn the_phase_basis_matrix_is_catmull_rom() {
        // Columns 0, 1, 2, 3 hold the bases of points i, i+1, i+2, i−1.
        for t in [0.0f32, 0.25, 0.6, 0.999] {
            let w = catmull_rom_weights(t / 4.0); // segment 0: i = 0
            let basis = |col: usize| {
                let m = [[0.0, 0.5, 0.0, -0.5], [-2.5, 2.0, -0.5, 1.0], [1.5, -1.5, 0.5, -0.5]];
                let c = [1.0, 0.0, 0.0, 0.0][col];
                c + m[0][col] * t + m[1][col] * t * t + m[2][col] * t * t * t
            };
            for (col, point) in [(0, 0), (1, 1), (2, 2), (3, 3)] {
                assert!((basis(col) - w[point]).abs() < 1e-6, "t {t} col {col}: {} vs {}", basis(col), w[point]);
            }
        }
    }
}
