// Per-frame values shared by every pass (see `Globals` in crates/renderer/src/renderer.rs).
struct Globals {
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    // The focus's shadow map, then the crowd's (used where w of light_dir is 1).
    light_view_proj: mat4x4<f32>,
    crowd_light_view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    // xyz: unit vector towards the light; w: 1 with the crowd's shadow map.
    light_dir: vec4<f32>,
    light_color: vec4<f32>,
    sky_color: vec4<f32>,
    horizon_color: vec4<f32>,
    ground_color: vec4<f32>,
    // x: grid fade distance (m), y: shadow-map texel size, z: ambient strength, w: fog distance (m).
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
