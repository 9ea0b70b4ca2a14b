//! Where the commands take the model and the character from: `--model` /
//! `--character`, else `MANN_MODEL` / `MANN_CHARACTER`, else the copies
//! built into the binary (`mann-builtin`), so `mann` runs from any folder.

use std::path::Path;

use anyhow::Context;
use controller::{Character, CharacterOptions, ControllerError};
use mann_builtin::{Asset, Source};

/// The model source for an optional `--model`.
pub fn model_source(flag: Option<&Path>) -> Source {
    Source::resolve(Asset::Model, flag)
}

/// The character source for an optional `--character`.
pub fn character_source(flag: Option<&Path>) -> Source {
    Source::resolve(Asset::Character, flag)
}

/// A character loop around the model from `source`.
pub fn character(source: &Source, options: CharacterOptions) -> anyhow::Result<Character> {
    let params = mann_builtin::load_model(source)?;
    let mann = mann_core::Mann::new(&params, mann_core::Precision::F32).map_err(|e| e.at(&source.name()))?;
    Character::new(mann, options).map_err(|e| match e {
        ControllerError::Schema(m) => {
            anyhow::anyhow!("{}: model does not fit the controller: {m}", source.name().display())
        }
        other => other.into(),
    })
}

/// The glTF character from `source`.
pub fn dog(source: &Source) -> anyhow::Result<renderer::Model> {
    mann_builtin::load_character(source).with_context(|| format!("loading the character {source}"))
}
