//! `mann-builtin`: the project's trained dog model and its character, built
//! into the binaries (`mann`, `mann-demo`) so that an installed binary
//! starts from any folder, and where a run takes them from.
//!
//! Order, first found wins:
//!
//! 1. the command line (`--model`, `--character`);
//! 2. the environment (`MANN_MODEL`, `MANN_CHARACTER`; an empty value counts as unset);
//! 3. the built-in copies of `assets/models/dog.safetensors` and `assets/dog.glb`
//!    (the files as they were when the binary was built).
//!
//! A path from the environment that does not exist is an error naming the
//! variable, never a silent fall-back to the built-in one.
//!
//! The default evaluation scripts of `mann eval` (`assets/scripts/eval`)
//! are built in as well ([`EVAL_SCRIPTS`], [`TERRAIN_EVAL_SCRIPTS`]);
//! `--scripts` / `--terrain-scripts` override them.
//!
//! The bytes live in this one small crate, used only by the two binaries,
//! so that the libraries and their test binaries stay 22 MB lighter.

use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};

use mann_core::MannParameters;
use mann_core::io::LoadOptions;

/// The built-in model file's bytes (`assets/models/dog.safetensors`).
#[cfg(not(target_family = "wasm"))]
pub static MODEL: &[u8] = include_bytes!("../../../assets/models/dog.safetensors");
/// The built-in character's bytes (`assets/dog.glb`).
#[cfg(not(target_family = "wasm"))]
pub static DOG: &[u8] = include_bytes!("../../../assets/dog.glb");

/// On the web the built-in copies are not in the `.wasm` (22 MB for the
/// model): the page fetches them and hands them over here, before
/// anything loads a [`Source::BuiltIn`], which then reads them as a native
/// binary reads its embedded copies.
#[cfg(target_family = "wasm")]
static FETCHED: [std::sync::OnceLock<Vec<u8>>; 2] = [std::sync::OnceLock::new(), std::sync::OnceLock::new()];

/// Gives the web build its built-in copy of `asset` (the page fetched it).
/// A second call for the same asset is refused and returns the bytes.
#[cfg(target_family = "wasm")]
pub fn provide(asset: Asset, bytes: Vec<u8>) -> Result<(), Vec<u8>> {
    FETCHED[asset as usize].set(bytes)
}

/// The evaluation scripts `mann eval` runs by default, by file stem in
/// name order: the `*.json` files of `assets/scripts/eval` (flat ground).
/// `--scripts DIR` overrides them. A test keeps this list equal to the folder.
pub static EVAL_SCRIPTS: EmbeddedScripts = EmbeddedScripts {
    folder: "assets/scripts/eval",
    scripts: &[
        ("actions", include_str!("../../../assets/scripts/eval/actions.json")),
        ("gaits", include_str!("../../../assets/scripts/eval/gaits.json")),
        ("jump", include_str!("../../../assets/scripts/eval/jump.json")),
        ("steer", include_str!("../../../assets/scripts/eval/steer.json")),
    ],
};

/// The scripts of `mann eval --terrain` (`assets/scripts/eval/terrain`);
/// `--terrain-scripts DIR` overrides them.
pub static TERRAIN_EVAL_SCRIPTS: EmbeddedScripts = EmbeddedScripts {
    folder: "assets/scripts/eval/terrain",
    scripts: &[
        ("canter", include_str!("../../../assets/scripts/eval/terrain/canter.json")),
        ("ramp", include_str!("../../../assets/scripts/eval/terrain/ramp.json")),
        ("trot", include_str!("../../../assets/scripts/eval/terrain/trot.json")),
        ("walk", include_str!("../../../assets/scripts/eval/terrain/walk.json")),
    ],
};

/// A folder of control scripts (JSON text) built into the binary.
#[derive(Debug)]
pub struct EmbeddedScripts {
    /// The workspace folder they were copied from.
    pub folder: &'static str,
    /// (file stem, JSON text), in name order.
    pub scripts: &'static [(&'static str, &'static str)],
}

impl fmt::Display for EmbeddedScripts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "built-in scripts ({})", self.folder)
    }
}

/// The two things a run needs and can take from outside.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Asset {
    /// The network (a `.safetensors` file or an AI4Animation folder).
    Model,
    /// The glTF character that is drawn.
    Character,
}

impl Asset {
    /// The environment variable that overrides the built-in one.
    pub fn env_var(self) -> &'static str {
        match self {
            Asset::Model => "MANN_MODEL",
            Asset::Character => "MANN_CHARACTER",
        }
    }

    /// The command-line flag that overrides everything else.
    pub fn flag(self) -> &'static str {
        match self {
            Asset::Model => "--model",
            Asset::Character => "--character",
        }
    }

    /// How the built-in copy is named in messages and errors.
    pub fn builtin_name(self) -> &'static str {
        match self {
            Asset::Model => "built-in model",
            Asset::Character => "built-in dog",
        }
    }

    /// The workspace file the built-in copy was made from.
    pub fn builtin_file(self) -> &'static str {
        match self {
            Asset::Model => "assets/models/dog.safetensors",
            Asset::Character => "assets/dog.glb",
        }
    }

    #[cfg(not(target_family = "wasm"))]
    fn bytes(self) -> &'static [u8] {
        match self {
            Asset::Model => MODEL,
            Asset::Character => DOG,
        }
    }

    /// What the page fetched (empty before: the loader then says the
    /// built-in copy is not a model or glTF file).
    #[cfg(target_family = "wasm")]
    fn bytes(self) -> &'static [u8] {
        FETCHED[self as usize].get().map_or(&[], Vec::as_slice)
    }
}

/// Where a run takes a model or character from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// Named on the command line.
    Flag { asset: Asset, path: PathBuf },
    /// Named by the asset's environment variable.
    Env { asset: Asset, path: PathBuf },
    /// The copy built into the binary.
    BuiltIn(Asset),
}

impl Source {
    /// The flag's path if given, else the environment variable's, else the built-in copy.
    pub fn resolve(asset: Asset, flag: Option<&Path>) -> Source {
        Source::resolve_with(asset, flag, std::env::var_os(asset.env_var()))
    }

    /// [`Source::resolve`] with the environment variable's value passed in.
    pub fn resolve_with(asset: Asset, flag: Option<&Path>, env: Option<OsString>) -> Source {
        match (flag, env) {
            (Some(path), _) => Source::Flag { asset, path: path.to_path_buf() },
            (None, Some(v)) if !v.is_empty() => Source::Env { asset, path: PathBuf::from(v) },
            _ => Source::BuiltIn(asset),
        }
    }

    /// What a path field (the app's Files panel) names: the built-in copy
    /// when the text is its name (as [`Source`]'s display shows it), else a path.
    pub fn from_text(asset: Asset, text: &str) -> Source {
        let text = text.trim();
        if text == asset.builtin_name() || text == Source::BuiltIn(asset).to_string() {
            Source::BuiltIn(asset)
        } else {
            Source::Flag { asset, path: PathBuf::from(text) }
        }
    }

    pub fn asset(&self) -> Asset {
        match self {
            Source::Flag { asset, .. } | Source::Env { asset, .. } | Source::BuiltIn(asset) => *asset,
        }
    }

    /// The file or folder, unless built in.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Source::Flag { path, .. } | Source::Env { path, .. } => Some(path),
            Source::BuiltIn(_) => None,
        }
    }

    /// The name that errors from the loaders use: the path, or `built-in model`/`built-in dog`.
    pub fn name(&self) -> PathBuf {
        self.path().map_or_else(|| PathBuf::from(self.asset().builtin_name()), Path::to_path_buf)
    }

    /// A short name for a panel: the file or folder name (the whole path if
    /// it has none), or `built-in model`/`built-in dog`.
    pub fn short_name(&self) -> String {
        match self.path() {
            Some(path) => {
                path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
            }
            None => self.asset().builtin_name().to_string(),
        }
    }

    /// Size in bytes (a folder: its files together; 0 if unreadable).
    pub fn bytes_len(&self) -> u64 {
        match self.path() {
            None => self.asset().bytes().len() as u64,
            Some(p) if p.is_dir() => std::fs::read_dir(p)
                .map(|d| d.filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).sum())
                .unwrap_or(0),
            Some(p) => std::fs::metadata(p).map(|m| m.len()).unwrap_or(0),
        }
    }

    /// A path from the environment must exist; a flag's path is left to
    /// the loader, whose error names it.
    pub fn check_exists(&self) -> Result<(), LoadError> {
        match self {
            Source::Env { asset, path } if !path.exists() => {
                Err(LoadError::MissingEnv { var: asset.env_var(), path: path.clone(), builtin: asset.builtin_name() })
            }
            Source::Flag { asset, path } if !path.exists() => {
                Err(LoadError::MissingFlag { flag: asset.flag(), path: path.clone() })
            }
            _ => Ok(()),
        }
    }
}

/// `path`, `path (from MANN_MODEL)` or `built-in model (assets/models/dog.safetensors)`.
impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Flag { path, .. } => write!(f, "{}", path.display()),
            Source::Env { asset, path } => write!(f, "{} (from {})", path.display(), asset.env_var()),
            Source::BuiltIn(asset) => write!(f, "{} ({})", asset.builtin_name(), asset.builtin_file()),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{var}={path}: no such file or folder (unset {var} to use the {builtin})")]
    MissingEnv { var: &'static str, path: PathBuf, builtin: &'static str },
    #[error("{flag} {path}: no such file or folder")]
    MissingFlag { flag: &'static str, path: PathBuf },
    #[error(transparent)]
    Model(#[from] mann_core::ModelError),
    #[error(transparent)]
    Character(#[from] renderer::GltfError),
}

/// The model's parameters, with the same checks for every source.
pub fn load_model(source: &Source) -> Result<MannParameters, LoadError> {
    load_model_with(source, &LoadOptions::default())
}

/// [`load_model`] with options (gating indices for AI4Animation folders).
pub fn load_model_with(source: &Source, options: &LoadOptions) -> Result<MannParameters, LoadError> {
    source.check_exists()?;
    match source.path() {
        Some(path) => Ok(mann_core::io::load_model_with(path, options)?),
        None => {
            let name = source.name();
            let params = mann_core::io::load_safetensors_from_bytes(Asset::Model.bytes(), &name)?;
            match &options.gating_indices {
                Some(given) if given != &params.config.gating_indices => Err(mann_core::ModelError::Metadata {
                    path: name,
                    key: "gating_indices".into(),
                    message: format!("the model records {:?}, {given:?} were asked for", params.config.gating_indices),
                }
                .into()),
                _ => Ok(params),
            }
        }
    }
}

/// The character, with the same checks for every source.
pub fn load_character(source: &Source) -> Result<renderer::Model, LoadError> {
    source.check_exists()?;
    Ok(match source.path() {
        Some(path) => renderer::Model::load(path)?,
        None => renderer::Model::from_slice(Asset::Character.bytes(), source.name())?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_beats_the_environment_which_beats_the_built_in_copy() {
        let flag = Path::new("a.safetensors");
        let env = || Some(OsString::from("/b.safetensors"));
        let s = Source::resolve_with(Asset::Model, Some(flag), env());
        assert_eq!(s, Source::Flag { asset: Asset::Model, path: flag.into() });
        let s = Source::resolve_with(Asset::Model, None, env());
        assert_eq!(s, Source::Env { asset: Asset::Model, path: "/b.safetensors".into() });
        assert_eq!(s.to_string(), "/b.safetensors (from MANN_MODEL)");
        assert_eq!(
            Source::from_text(Asset::Model, " built-in model (assets/models/dog.safetensors) "),
            Source::BuiltIn(Asset::Model)
        );
        assert_eq!(Source::from_text(Asset::Model, "built-in model"), Source::BuiltIn(Asset::Model));
        assert_eq!(
            Source::from_text(Asset::Model, "m.safetensors"),
            Source::Flag { asset: Asset::Model, path: "m.safetensors".into() }
        );
        assert_eq!(Source::from_text(Asset::Model, "a/b/m.safetensors").short_name(), "m.safetensors");
        assert_eq!(Source::BuiltIn(Asset::Model).short_name(), "built-in model");
        for unset in [None, Some(OsString::new())] {
            let s = Source::resolve_with(Asset::Character, None, unset);
            assert_eq!(s, Source::BuiltIn(Asset::Character));
            assert_eq!(s.to_string(), "built-in dog (assets/dog.glb)");
        }
    }

    #[test]
    fn the_built_in_copies_load_as_the_workspace_files_do() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let built_in = load_model(&Source::BuiltIn(Asset::Model)).unwrap();
        let file = mann_core::io::load_model(&root.join(Asset::Model.builtin_file())).unwrap();
        assert_eq!(built_in, file);
        let dog = load_character(&Source::BuiltIn(Asset::Character)).unwrap();
        assert_eq!(dog.source, Path::new("built-in dog"));
        let file = renderer::Model::load(root.join(Asset::Character.builtin_file())).unwrap();
        assert_eq!(dog.nodes.len(), file.nodes.len());
        assert_eq!(dog.primitives[0].vertices.len(), file.primitives[0].vertices.len());
    }

    #[test]
    fn the_built_in_eval_scripts_are_the_workspace_folders() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for embedded in [&EVAL_SCRIPTS, &TERRAIN_EVAL_SCRIPTS] {
            let dir = root.join(embedded.folder);
            let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .map(|p| (p.file_stem().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
                .collect();
            files.sort();
            let built_in: Vec<(String, String)> =
                embedded.scripts.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
            // A script added to (or removed from) the folder must be added here too.
            assert_eq!(built_in, files, "{}", dir.display());
        }
        assert_eq!(EVAL_SCRIPTS.to_string(), "built-in scripts (assets/scripts/eval)");
    }

    #[test]
    fn a_missing_override_names_where_it_came_from() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.glb");
        let env = Source::resolve_with(Asset::Character, None, Some(missing.clone().into()));
        let e = load_character(&env).unwrap_err().to_string();
        assert!(e.starts_with("MANN_CHARACTER=") && e.contains("nope.glb") && e.contains("built-in dog"), "{e}");
        let flag = Source::resolve_with(Asset::Model, Some(&missing), None);
        let e = load_model(&flag).unwrap_err().to_string();
        assert!(e.starts_with("--model ") && e.contains("nope.glb"), "{e}");
        // Gating indices asked of the built-in model must be the ones it records.
        let options = LoadOptions { gating_indices: Some(vec![0, 1]) };
        let e = load_model_with(&Source::BuiltIn(Asset::Model), &options).unwrap_err().to_string();
        assert!(e.contains("built-in model") && e.contains("gating_indices"), "{e}");
    }
}
