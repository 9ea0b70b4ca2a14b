// Directional light with a shadow map (3x3 PCF, or one tap: the PCF constant;
// none without SHADOWS), hemispheric sky/ground ambient.
@group(0) @binding(1) var shadow_map: texture_depth_2d_array;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

// Layer 0 is the focus's map; where a point lies outside it, layer 1, the
// crowd's (coarser, around the same centre), if it was drawn.
fn shadow_factor(world: vec3<f32>, normal: vec3<f32>) -> f32 {
    if (!SHADOWS) {
        return 1.0;
    }
    // Normal offset hides acne on surfaces grazing the light.
    let q = vec4<f32>(world + normal * 0.01, 1.0);
    var p = g.light_view_proj * q;
    var layer = 0;
    if (!in_shadow_map(p)) {
        if (g.light_dir.w < 0.5) {
            return 1.0;
        }
        p = g.crowd_light_view_proj * q;
        layer = 1;
        if (!in_shadow_map(p)) {
            return 1.0;
        }
    }
    let ndc = p.xyz / p.w;
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    if (!PCF) {
        return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, layer, ndc.z - 0.0015);
    }
    var lit = 0.0;
    let texel = g.params.y;
    for (var y = -1; y <= 1; y++) {
        for (var x = -1; x <= 1; x++) {
            lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(f32(x), f32(y)) * texel, layer, ndc.z - 0.0015);
        }
    }
    return lit / 9.0;
}

fn in_shadow_map(p: vec4<f32>) -> bool {
    let ndc = p.xyz / p.w;
    return all(abs(ndc.xy) <= vec2<f32>(1.0)) && ndc.z <= 1.0;
}

fn ambient(normal: vec3<f32>) -> vec3<f32> {
    let up = normal.y * 0.5 + 0.5;
    return mix(g.ground_color.rgb * 0.6, g.sky_color.rgb, up) * g.params.z;
}

fn fog(color: vec3<f32>, world: vec3<f32>) -> vec3<f32> {
    let d = length(world - g.eye.xyz);
    let f = clamp((d - g.params.w * 0.5) / g.params.w, 0.0, 1.0);
    return mix(color, g.horizon_color.rgb, f * f);
}
