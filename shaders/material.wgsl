// A glTF material (group 2), read by the mesh pass and the alpha-cutout shadow pass.
struct Material {
    base_color: vec4<f32>,
    // x: alpha cutoff, y: normal map scale, z: 1 with a normal map, else 0,
    // w: roughness factor with a metallic-roughness map, else -1 (the fixed
    // highlight every other material has).
    params: vec4<f32>,
};

@group(2) @binding(0) var<uniform> material: Material;
@group(2) @binding(1) var base_texture: texture_2d<f32>;
@group(2) @binding(2) var base_sampler: sampler;
@group(2) @binding(3) var normal_texture: texture_2d<f32>;
@group(2) @binding(4) var roughness_texture: texture_2d<f32>;
