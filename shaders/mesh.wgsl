// Skinned (skinning.wgsl), lit, shadowed character mesh.
struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
};

struct Material {
    base_color: vec4<f32>,
};

@group(2) @binding(0) var<uniform> material: Material;
@group(2) @binding(1) var base_texture: texture_2d<f32>;
@group(2) @binding(2) var base_sampler: sampler;

@vertex
fn vs_main(v: VsIn) -> VsOut {
    let skin = skin_matrix(v);
    let world = skin * vec4<f32>(v.position, 1.0);
    var out: VsOut;
    out.clip = g.view_proj * world;
    out.world = world.xyz;
    // Palettes carry rotations and uniform scale only, so the upper 3x3 maps normals.
    out.normal = (skin * vec4<f32>(v.normal, 0.0)).xyz;
    out.uv = v.uv;
    out.color = v.color;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let base = material.base_color * textureSample(base_texture, base_sampler, in.uv) * in.color;
    var n = normalize(in.normal);
    if (!front) {
        n = -n;
    }
    let l = normalize(g.light_dir.xyz);
    let v = normalize(g.eye.xyz - in.world);
    let h = normalize(l + v);
    let shadow = shadow_factor(in.world, n);
    let diffuse = max(dot(n, l), 0.0) * shadow;
    let specular = pow(max(dot(n, h), 0.0), 24.0) * 0.06 * shadow;
    // A faint rim keeps dark coats readable against the ground.
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.08;
    let color = base.rgb * (g.light_color.rgb * diffuse + ambient(n)) + g.light_color.rgb * specular + g.sky_color.rgb * rim;
    return vec4<f32>(fog(color, in.world), 1.0);
}
