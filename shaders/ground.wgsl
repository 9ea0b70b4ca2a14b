// Ground plane y = 0 with a 1 m / 0.25 m grid that fades with distance,
// receiving the character's shadow.
struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VsOut {
    // Two triangles of a square centred under the camera.
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let half_size = g.params.w * 2.0;
    let c = corners[i] * half_size + floor(g.eye.xz);
    var out: VsOut;
    out.world = vec3<f32>(c.x, 0.0, c.y);
    out.clip = g.view_proj * vec4<f32>(out.world, 1.0);
    return out;
}

fn grid(p: vec2<f32>, spacing: f32) -> f32 {
    let c = p / spacing;
    let d = abs(fract(c - 0.5) - 0.5) / fwidth(c);
    return 1.0 - min(min(d.x, d.y), 1.0);
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let n = vec3<f32>(0.0, 1.0, 0.0);
    let dist = length(in.world - g.eye.xyz);
    let fade = 1.0 - smoothstep(g.params.x * 0.3, g.params.x, dist);
    var lines = grid(in.world.xz, 1.0) * 0.5;
    if (FINE_GRID) {
        lines = max(lines, grid(in.world.xz, 0.25) * 0.2);
    }
    lines *= fade;
    let albedo = g.ground_color.rgb * (1.0 - lines);
    let l = normalize(g.light_dir.xyz);
    let shadow = shadow_factor(in.world, n);
    let color = albedo * (g.light_color.rgb * max(dot(n, l), 0.0) * shadow + ambient(n));
    return vec4<f32>(fog(color, in.world), 1.0);
}
