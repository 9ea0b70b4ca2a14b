// Depth-only pass from the light: the same skinning as mesh.wgsl.
struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) joints: vec4<u32>,
    @location(5) weights: vec4<f32>,
};

@group(1) @binding(0) var<storage, read> palette: array<mat4x4<f32>>;

@vertex
fn vs_main(v: VsIn) -> @builtin(position) vec4<f32> {
    let skin = palette[v.joints.x] * v.weights.x + palette[v.joints.y] * v.weights.y
        + palette[v.joints.z] * v.weights.z + palette[v.joints.w] * v.weights.w;
    return g.light_view_proj * (skin * vec4<f32>(v.position, 1.0));
}
