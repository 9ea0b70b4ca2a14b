// Full-screen sky gradient from the horizon to the zenith (FLAT_SKY: the
// horizon colour), drawn where nothing else was.
@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> FullScreen {
    // On the far plane, so the depth test keeps it behind the scene.
    return full_screen(i, 1.0);
}

@fragment
fn fs_main(in: FullScreen) -> @location(0) vec4<f32> {
    if (FLAT_SKY) {
        return vec4<f32>(g.horizon_color.rgb, 1.0);
    }
    let far = g.inv_view_proj * vec4<f32>(in.ndc, 1.0, 1.0);
    let dir = normalize(far.xyz / far.w - g.eye.xyz);
    let t = pow(clamp(dir.y, 0.0, 1.0), 0.6);
    return vec4<f32>(mix(g.horizon_color.rgb, g.sky_color.rgb, t), 1.0);
}
