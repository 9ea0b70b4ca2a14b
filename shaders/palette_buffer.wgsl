// The frame's palettes in a storage buffer, one matrix per slot.
@group(1) @binding(0) var<storage, read> palette: array<mat4x4<f32>>;

fn palette_matrix(slot: u32) -> mat4x4<f32> {
    return palette[slot];
}
