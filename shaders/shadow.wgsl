// Depth-only pass from the light, skinned as the mesh pass (skinning.wgsl).
fn light_clip(v: VsIn) -> vec4<f32> {
    return g.light_view_proj * (skin_matrix(v) * vec4<f32>(v.position, 1.0));
}

@vertex
fn vs_main(v: VsIn) -> @builtin(position) vec4<f32> {
    return light_clip(v);
}

// Masked and blended materials (material.wgsl): texels below the alpha
// cutoff cast no shadow.
struct MaskedOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) alpha: f32,
};

@vertex
fn vs_masked(v: VsIn) -> MaskedOut {
    var out: MaskedOut;
    out.clip = light_clip(v);
    out.uv = v.uv;
    out.alpha = v.color.a;
    return out;
}

@fragment
fn fs_masked(in: MaskedOut) {
    let alpha = material.base_color.a * textureSample(base_texture, base_sampler, in.uv).a * in.alpha;
    if (alpha < material.params.x) {
        discard;
    }
}
