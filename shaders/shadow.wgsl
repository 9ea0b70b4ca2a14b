// Depth-only pass from the light, skinned as the mesh pass (skinning.wgsl).
@vertex
fn vs_main(v: VsIn) -> @builtin(position) vec4<f32> {
    let skin = skin_matrix(v);
    return g.light_view_proj * (skin * vec4<f32>(v.position, 1.0));
}
