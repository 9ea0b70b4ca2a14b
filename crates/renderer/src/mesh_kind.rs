//! Which mesh pipeline draws a primitive: its material's alpha mode and
//! whether back faces are drawn (six kinds, each its own pipeline).

use crate::model::{AlphaMode, Material};

/// Which mesh pipeline draws a primitive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct MeshKind {
    pub alpha: Alpha,
    pub double_sided: bool,
}

/// The shader's `ALPHA_MODE` (see `mesh.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Alpha {
    Opaque = 0,
    Mask = 1,
    Blend = 2,
}

impl MeshKind {
    pub const COUNT: usize = 6;

    pub fn of(material: &Material) -> MeshKind {
        let alpha = match material.alpha_mode {
            AlphaMode::Opaque => Alpha::Opaque,
            AlphaMode::Mask { .. } => Alpha::Mask,
            AlphaMode::Blend => Alpha::Blend,
        };
        MeshKind { alpha, double_sided: material.double_sided }
    }

    pub fn index(self) -> usize {
        self.alpha as usize * 2 + self.double_sided as usize
    }

    pub fn from_index(i: usize) -> MeshKind {
        let alpha = [Alpha::Opaque, Alpha::Mask, Alpha::Blend][i / 2];
        MeshKind { alpha, double_sided: i % 2 == 1 }
    }
}

/// Whether a primitive casts its shadow with the masked (unculled) shadow pipeline.
pub(crate) fn casts_masked(kind: MeshKind) -> bool {
    kind.alpha != Alpha::Opaque || kind.double_sided
}

/// The opaque mesh kinds in drawing order (blended ones are sorted).
pub(crate) const OPAQUE_KINDS: [MeshKind; 4] = [
    MeshKind { alpha: Alpha::Opaque, double_sided: false },
    MeshKind { alpha: Alpha::Opaque, double_sided: true },
    MeshKind { alpha: Alpha::Mask, double_sided: false },
    MeshKind { alpha: Alpha::Mask, double_sided: true },
];
