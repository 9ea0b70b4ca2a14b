// One triangle covering the whole target, drawn as vertices 0..3 with no
// vertex buffer (the sky and the upscale pass).
struct FullScreen {
    @builtin(position) clip: vec4<f32>,
    // The corner in normalised device coordinates; interpolated, the fragment's.
    @location(0) ndc: vec2<f32>,
};

// Vertex `i` of the triangle at clip-space `depth`.
fn full_screen(i: u32, depth: f32) -> FullScreen {
    let ndc = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    return FullScreen(vec4<f32>(ndc, depth, 1.0), ndc);
}
