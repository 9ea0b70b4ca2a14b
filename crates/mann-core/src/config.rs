use serde::{Deserialize, Serialize};

use crate::ParamsError;

/// The 19 gating inputs of the paper (indices into the 480-d input): the
/// velocities of the four paws (285–287, 345–347, 393–395, 441–443), the
/// desired speed of the current trajectory sample (84) and its six action
/// weights (85–90).
pub const PAPER_GATING_INDICES: [usize; 19] =
    [285, 286, 287, 345, 346, 347, 393, 394, 395, 441, 442, 443, 84, 85, 86, 87, 88, 89, 90];

/// Hidden width of the gating network in the paper.
pub const PAPER_GATING_HIDDEN: usize = 32;

/// Which network a model is: the two share the motion prediction network
/// (K expert weight sets blended per frame) and differ in what blends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Mode-Adaptive Neural Network (Zhang et al. 2018): a gating network
    /// computes the blend from chosen inputs.
    #[default]
    Mann,
    /// Phase-Functioned Neural Network (Holden et al. 2017): the blend is a
    /// cubic Catmull-Rom spline of the phase over [`PFNN_CONTROL_POINTS`]
    /// cyclic control points (the experts); no gating network. The phase
    /// travels in the input row (after the features) and the last output is
    /// its increment.
    Pfnn,
}

/// Control points (experts) of a PFNN.
pub const PFNN_CONTROL_POINTS: usize = 4;

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Mann => "mann",
            Self::Pfnn => "pfnn",
        }
    }

    /// For error messages: the name and what blends the experts.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Mann => "MANN model (gating network)",
            Self::Pfnn => "PFNN model (phase function)",
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mann" => Ok(Self::Mann),
            "pfnn" => Ok(Self::Pfnn),
            other => Err(format!("unknown model kind `{other}` (expected mann or pfnn)")),
        }
    }
}

/// The blend of the [`PFNN_CONTROL_POINTS`] control points at `phase` (in
/// cycles; taken modulo 1): cubic Catmull-Rom through the cyclic control
/// points, as Holden et al. 2017. The coefficients sum to one; between
/// control points the outer two are negative.
pub fn catmull_rom_weights(phase: f32) -> [f32; PFNN_CONTROL_POINTS] {
    const N: usize = PFNN_CONTROL_POINTS;
    let s = phase.rem_euclid(1.0) * N as f32;
    let f = s.floor();
    let t = s - f;
    // `f` is 0..=N (N when rounding lifts 0.99999997 × 4 to 4, which wraps
    // to control point 0 with t = 0, the same point); NaN casts to 0.
    let i1 = (f as usize) % N;
    let (t2, t3) = (t * t, t * t * t);
    let mut w = [0.0; N];
    w[(i1 + N - 1) % N] += -0.5 * t + t2 - 0.5 * t3;
    w[i1] += 1.0 - 2.5 * t2 + 1.5 * t3;
    w[(i1 + 1) % N] += 0.5 * t + 2.0 * t2 - 1.5 * t3;
    w[(i1 + 2) % N] += -0.5 * t2 + 0.5 * t3;
    w
}

/// Sizes of a model: the motion prediction network I → H → H → O with K
/// experts, and for a MANN the gating network G → gating_hidden →
/// gating_hidden → K (a PFNN has none: `gating_hidden` 0, no indices).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MannConfig {
    pub inputs: usize,
    pub outputs: usize,
    pub hidden: usize,
    pub experts: usize,
    pub gating_hidden: usize,
    /// Dimensions of the normalised input that feed the gating network.
    pub gating_indices: Vec<usize>,
    /// MANN or PFNN (absent in older checkpoints: MANN).
    #[serde(default)]
    pub kind: ModelKind,
}

impl MannConfig {
    /// The paper's network: 480 → 512 → 512 → 363 with 8 experts, gated by
    /// the 19 inputs of [`PAPER_GATING_INDICES`].
    pub fn paper() -> Self {
        Self::paper_io(8, 512)
    }

    /// The paper's inputs, outputs and gating with another expert count and
    /// hidden width.
    pub fn paper_io(experts: usize, hidden: usize) -> Self {
        Self {
            inputs: 480,
            outputs: 363,
            hidden,
            experts,
            gating_hidden: PAPER_GATING_HIDDEN,
            gating_indices: PAPER_GATING_INDICES.to_vec(),
            kind: ModelKind::Mann,
        }
    }

    /// A PFNN of `inputs` features (the phase comes in addition) → H → H →
    /// `outputs` (the last of them the phase increment), with
    /// [`PFNN_CONTROL_POINTS`] control points.
    pub fn pfnn(inputs: usize, outputs: usize, hidden: usize) -> Self {
        Self {
            inputs,
            outputs,
            hidden,
            experts: PFNN_CONTROL_POINTS,
            gating_hidden: 0,
            gating_indices: vec![],
            kind: ModelKind::Pfnn,
        }
    }

    /// The paper's PFNN baseline: the MANN's 480 inputs (plus the phase) →
    /// H → H → 363 outputs plus the phase increment.
    pub fn paper_pfnn(hidden: usize) -> Self {
        Self::pfnn(480, 364, hidden)
    }

    /// Values of one input row handed to the runtime: the features, and
    /// for a PFNN the raw phase in [0, 1) after them.
    pub fn row_inputs(&self) -> usize {
        self.inputs + usize::from(self.kind == ModelKind::Pfnn)
    }

    pub fn gating_inputs(&self) -> usize {
        self.gating_indices.len()
    }

    /// Number of parameters of the motion prediction experts (weights and biases).
    pub fn expert_parameter_count(&self) -> usize {
        let (i, h, o) = (self.inputs, self.hidden, self.outputs);
        self.experts * (h * i + h + h * h + h + o * h + o)
    }

    /// Checks that every size is at least one and every gating index lies
    /// inside the input; for a PFNN, that there are 4 control points and no
    /// gating network.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if self.kind == ModelKind::Pfnn {
            let sizes = [("inputs", self.inputs), ("outputs", self.outputs), ("hidden", self.hidden)];
            if let Some((field, _)) = sizes.iter().find(|(_, v)| *v == 0) {
                return Err(ParamsError::Config { field, message: "must be at least 1".into() });
            }
            if self.experts != PFNN_CONTROL_POINTS {
                return Err(ParamsError::Config {
                    field: "experts",
                    message: format!("is {}; a PFNN has {PFNN_CONTROL_POINTS} control points", self.experts),
                });
            }
            if self.gating_hidden != 0 || !self.gating_indices.is_empty() {
                return Err(ParamsError::Config {
                    field: "gating_hidden",
                    message: "must be 0 with no gating indices: a PFNN has no gating network".into(),
                });
            }
            return Ok(());
        }
        let sizes = [
            ("inputs", self.inputs),
            ("outputs", self.outputs),
            ("hidden", self.hidden),
            ("experts", self.experts),
            ("gating_hidden", self.gating_hidden),
            ("gating_indices", self.gating_indices.len()),
        ];
        for (field, value) in sizes {
            if value == 0 {
                let message = if field == "gating_indices" { "is empty" } else { "must be at least 1" };
                return Err(ParamsError::Config { field, message: message.into() });
            }
        }
        if let Some(&bad) = self.gating_indices.iter().find(|&&i| i >= self.inputs) {
            return Err(ParamsError::Config {
                field: "gating_indices",
                message: format!("holds {bad}, outside the {} inputs", self.inputs),
            });
        }
        Ok(())
    }
}
