use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("dataset: {0}")]
    Dataset(String),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Model(#[from] mann_core::ModelError),
    #[error("loss plot: {0}")]
    Plot(String),
    #[error("training configuration: {0}")]
    Config(String),
    #[error("training diverged at epoch {epoch}, batch {batch}: the loss is {loss}")]
    Diverged { epoch: usize, batch: usize, loss: f32 },
    #[error("training diverged in epoch {epoch}: the {which} loss is {loss}; nothing of this epoch was saved")]
    EpochDiverged { epoch: usize, which: &'static str, loss: f64 },
}
