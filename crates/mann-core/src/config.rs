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

/// Sizes of a MANN: the motion prediction network I → H → H → O with K
/// experts, and the gating network G → gating_hidden → gating_hidden → K.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MannConfig {
    pub inputs: usize,
    pub outputs: usize,
    pub hidden: usize,
    pub experts: usize,
    pub gating_hidden: usize,
    /// Dimensions of the normalised input that feed the gating network.
    pub gating_indices: Vec<usize>,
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
        }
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
    /// inside the input.
    pub fn validate(&self) -> Result<(), ParamsError> {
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
