// Skinned (skinning.wgsl), lit, shadowed character mesh with a glTF
// material (material.wgsl). ALPHA_MODE: 0 opaque, 1 mask (discard below
// the cutoff), 2 blend (alpha out).
struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) tangent: vec4<f32>,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    let skin = skin_matrix(v);
    let world = skin * vec4<f32>(v.position, 1.0);
    var out: VsOut;
    out.clip = g.view_proj * world;
    out.world = world.xyz;
    // Palettes carry rotations and uniform scale only, so the upper 3x3 maps normals.
    out.normal = (skin * vec4<f32>(v.normal, 0.0)).xyz;
    out.tangent = vec4<f32>((skin * vec4<f32>(v.tangent.xyz, 0.0)).xyz, v.tangent.w);
    out.uv = v.uv;
    out.color = v.color;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let base = material.base_color * textureSample(base_texture, base_sampler, in.uv) * in.color;
    var n = normalize(in.normal);
    if (material.params.z > 0.5) {
        // Tangent-space normal map; the tangent re-orthogonalised to the interpolated normal.
        let m = textureSample(normal_texture, base_sampler, in.uv).xyz * 2.0 - 1.0;
        let t = normalize(in.tangent.xyz - n * dot(n, in.tangent.xyz));
        let b = cross(n, t) * in.tangent.w;
        n = normalize(t * (m.x * material.params.y) + b * (m.y * material.params.y) + n * m.z);
    }
    if (!front) {
        n = -n;
    }
    let l = normalize(g.light_dir.xyz);
    let v = normalize(g.eye.xyz - in.world);
    let h = normalize(l + v);
    let shadow = shadow_factor(in.world, n);
    let diffuse = max(dot(n, l), 0.0) * shadow;
    var specular = pow(max(dot(n, h), 0.0), 24.0) * 0.06 * shadow;
    if (material.params.w >= 0.0) {
        // Normalised Blinn-Phong from the roughness (exponent 2/r^4 - 2, a
        // dielectric's 4 %): matte fur gets a broad dim sheen, a wet nose a
        // small bright highlight.
        let r = clamp(material.params.w * textureSample(roughness_texture, base_sampler, in.uv).g, 0.05, 1.0);
        let e = clamp(2.0 / (r * r * r * r) - 2.0, 2.0, 512.0);
        specular = pow(max(dot(n, h), 0.0), e) * (e + 2.0) / 8.0 * 0.04 * shadow;
    }
    // A faint rim keeps dark coats readable against the ground.
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.08;
    let color = base.rgb * (g.light_color.rgb * diffuse + ambient(n)) + g.light_color.rgb * specular + g.sky_color.rgb * rim;
    // After every texture sample: derivatives need all of a quad's pixels.
    if (ALPHA_MODE == 1u && base.a < material.params.x) {
        discard;
    }
    let alpha = select(1.0, base.a, ALPHA_MODE == 2u);
    return vec4<f32>(fog(color, in.world), alpha);
}
