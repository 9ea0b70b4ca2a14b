// The scene drawn at a reduced size, scaled up (bilinear) onto the whole
// target. The texture is read through a non-sRGB view (raw encoded bytes:
// the fast path of a software sampler) and decoded here when DECODE_SRGB.
@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VsOut {
    let v = full_screen(i, 0.0);
    return VsOut(v.clip, vec2<f32>(v.ndc.x * 0.5 + 0.5, 0.5 - v.ndc.y * 0.5));
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let c = textureSampleLevel(scene, scene_sampler, in.uv, 0.0);
    if (DECODE_SRGB) {
        let linear = select(pow((c.rgb + 0.055) / 1.055, vec3<f32>(2.4)), c.rgb / 12.92, c.rgb <= vec3<f32>(0.04045));
        return vec4<f32>(linear, c.a);
    }
    return c;
}
