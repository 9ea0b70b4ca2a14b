// Linear-blend skinning shared by the mesh and shadow passes: 4 joints and
// weights per vertex against a per-model matrix palette (group 1).
struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) joints: vec4<u32>,
    @location(5) weights: vec4<f32>,
    // xyz: tangent, w: bitangent sign.
    @location(6) tangent: vec4<f32>,
};

@group(1) @binding(0) var<storage, read> palette: array<mat4x4<f32>>;

fn skin_matrix(v: VsIn) -> mat4x4<f32> {
    return palette[v.joints.x] * v.weights.x + palette[v.joints.y] * v.weights.y
        + palette[v.joints.z] * v.weights.z + palette[v.joints.w] * v.weights.w;
}
