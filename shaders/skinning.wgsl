// Linear-blend skinning shared by the mesh and shadow passes: 4 joints and
// weights per vertex against the instance's matrix palette, which starts at
// slot `palette_base` (a per-instance attribute) of the frame's palettes
// (group 1: every instance of every model, one after another). Where the
// palettes live is the part before this one: palette_buffer.wgsl (a
// storage buffer) or palette_texture.wgsl (WebGL2, which has none).
struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) joints: vec4<u32>,
    @location(5) weights: vec4<f32>,
    // xyz: tangent, w: bitangent sign.
    @location(6) tangent: vec4<f32>,
    @location(7) palette_base: u32,
};

fn skin_matrix(v: VsIn) -> mat4x4<f32> {
    let j = v.joints + vec4<u32>(v.palette_base);
    return palette_matrix(j.x) * v.weights.x + palette_matrix(j.y) * v.weights.y
        + palette_matrix(j.z) * v.weights.z + palette_matrix(j.w) * v.weights.w;
}
