//! Batches as [`ndarray`] views (feature `ndarray`): one row per character.

use ndarray::{ArrayView2, ArrayViewMut2};

use crate::{Mann, Scratch, ShapeError};

/// An array handed to [`Mann::evaluate_array`] does not fit the model.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArrayError {
    #[error("{array} array has shape {found:?}, expected {expected:?}")]
    Shape { array: &'static str, expected: [usize; 2], found: [usize; 2] },
    /// Outputs are written in place, so they must be row-major and contiguous.
    #[error("{array} array is not in standard (row-major, contiguous) layout")]
    Layout { array: &'static str },
    /// The scratch is too small or was made for another model.
    #[error(transparent)]
    Scratch(#[from] ShapeError),
}

fn check(array: &'static str, expected: [usize; 2], found: (usize, usize)) -> Result<(), ArrayError> {
    let found = [found.0, found.1];
    if found == expected { Ok(()) } else { Err(ArrayError::Shape { array, expected, found }) }
}

impl Mann {
    /// N characters at once, as [`Mann::evaluate_batch`]: `input` is N ×
    /// [`Mann::row_inputs`] (unnormalised; any layout, e.g. a column range of a wider matrix),
    /// `output` N × O and `gating` N × K, both in standard layout (as
    /// [`ndarray::Array2::zeros`] makes them). Allocates nothing.
    ///
    /// ```
    /// use mann_core::{Mann, MannConfig, MannParameters, Precision};
    /// use ndarray::Array2;
    ///
    /// let net = Mann::new(&MannParameters::random(MannConfig::paper_io(2, 16), 1), Precision::F32)?;
    /// let c = net.config().clone();
    /// let input = Array2::<f32>::zeros((3, c.inputs));
    /// let (mut output, mut gating) = (Array2::zeros((3, c.outputs)), Array2::zeros((3, c.experts)));
    /// net.evaluate_array(input.view(), output.view_mut(), gating.view_mut(), &mut net.batch_scratch(3))?;
    /// assert!((gating.row(0).sum() - 1.0).abs() < 1e-5);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn evaluate_array(
        &self,
        input: ArrayView2<'_, f32>,
        mut output: ArrayViewMut2<'_, f32>,
        mut gating: ArrayViewMut2<'_, f32>,
        scratch: &mut Scratch,
    ) -> Result<(), ArrayError> {
        let c = self.config();
        let n = input.nrows();
        check("input", [n, c.row_inputs()], input.dim())?;
        check("output", [n, c.outputs], output.dim())?;
        check("gating", [n, c.experts], gating.dim())?;
        let output = output.as_slice_mut().ok_or(ArrayError::Layout { array: "output" })?;
        let gating = gating.as_slice_mut().ok_or(ArrayError::Layout { array: "gating" })?;
        self.check_batch(n, output.len(), gating.len(), scratch)?;
        self.forward(input.rows().into_iter(), output, gating, scratch);
        Ok(())
    }
}
