// The frame's palettes in an RGBA32 float texture, for adapters without
// storage buffers in the vertex stage (WebGL2): a matrix is four texels
// (its columns) side by side, PALETTE_ROW_MATRICES (set by the renderer)
// matrices a row.

@group(1) @binding(0) var palette: texture_2d<f32>;

fn palette_matrix(slot: u32) -> mat4x4<f32> {
    let x = i32((slot % PALETTE_ROW_MATRICES) * 4u);
    let y = i32(slot / PALETTE_ROW_MATRICES);
    return mat4x4<f32>(
        textureLoad(palette, vec2<i32>(x, y), 0),
        textureLoad(palette, vec2<i32>(x + 1, y), 0),
        textureLoad(palette, vec2<i32>(x + 2, y), 0),
        textureLoad(palette, vec2<i32>(x + 3, y), 0),
    );
}
