// A height field as the ground (crates/renderer/src/terrain_mesh.rs): the
// flat ground's 1 m / 0.25 m grid in world x/z, brown height contours
// every 0.1 m (bolder every 0.5 m), a warmer tint on slopes, lit by the
// sun with the character's shadow and faded into the fog like the flat
// ground. Level terrain looks exactly like the flat ground.
struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var out: VsOut;
    out.world = v.position;
    out.normal = v.normal;
    out.clip = g.view_proj * vec4<f32>(v.position, 1.0);
    return out;
}

// Antialiased lines where `c` crosses an integer, `width_px` pixels wide.
fn lines_w(c: f32, width_px: f32) -> f32 {
    let d = abs(fract(c - 0.5) - 0.5) / max(fwidth(c), 1e-6);
    return 1.0 - clamp(d - 0.5 * width_px + 0.5, 0.0, 1.0);
}

fn lines1(c: f32) -> f32 {
    let d = abs(fract(c - 0.5) - 0.5) / max(fwidth(c), 1e-6);
    return 1.0 - min(d, 1.0);
}

fn grid(p: vec2<f32>, spacing: f32) -> f32 {
    return max(lines1(p.x / spacing), lines1(p.y / spacing));
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal);
    let dist = length(in.world - g.eye.xyz);
    let fade = 1.0 - smoothstep(g.params.x * 0.3, g.params.x, dist);
    // The x/z grid bends over the ground's shape; contours mark equal
    // heights (every 0.1 m, stronger every 0.5 m, which reach further than
    // the grid so distant slopes still read). Only on slopes: on level
    // ground a contour would fill whole plateaus.
    let xz = max(grid(in.world.xz, 1.0) * 0.5, grid(in.world.xz, 0.25) * 0.2) * fade;
    let on_slope = smoothstep(0.0003, 0.003, 1.0 - n.y);
    let far_fade = 1.0 - smoothstep(g.params.x, g.params.x * 2.5, dist);
    let minor = lines_w(in.world.y / 0.1, 1.5) * 0.45 * fade;
    let major = lines_w(in.world.y / 0.5, 2.0) * 0.75 * far_fade;
    let contour = max(minor, major) * on_slope;
    // Level ground keeps the flat grid's colour; slopes turn warmer with steepness.
    let steep = smoothstep(0.001, 0.04, 1.0 - n.y);
    let base = mix(g.ground_color.rgb, g.ground_color.rgb * vec3<f32>(1.14, 0.98, 0.80), steep);
    let contour_color = g.ground_color.rgb * vec3<f32>(0.75, 0.5, 0.3);
    let albedo = mix(base * (1.0 - xz), contour_color, contour);
    let l = normalize(g.light_dir.xyz);
    let shadow = shadow_factor(in.world, n);
    let color = albedo * (g.light_color.rgb * max(dot(n, l), 0.0) * shadow + ambient(n));
    return vec4<f32>(fog(color, in.world), 1.0);
}
