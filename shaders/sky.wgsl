// Full-screen sky gradient from the horizon to the zenith (FLAT_SKY: the
// horizon colour), drawn where nothing else was.
struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VsOut {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: VsOut;
    out.clip = vec4<f32>(xy, 1.0, 1.0);
    out.ndc = xy;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    if (FLAT_SKY) {
        return vec4<f32>(g.horizon_color.rgb, 1.0);
    }
    let far = g.inv_view_proj * vec4<f32>(in.ndc, 1.0, 1.0);
    let dir = normalize(far.xyz / far.w - g.eye.xyz);
    let t = pow(clamp(dir.y, 0.0, 1.0), 0.6);
    return vec4<f32>(mix(g.horizon_color.rgb, g.sky_color.rgb, t), 1.0);
}
