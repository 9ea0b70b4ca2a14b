//! glTF/GLB bytes → validated character → rest pose, bounds and palette.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = renderer::Model::from_slice(data, "fuzz.glb") {
        let _ = m.rest_bounds();
        let mut palette = Vec::new();
        m.palette_from_world(&m.rest_world(), renderer::glam::Mat4::IDENTITY, &mut palette);
    }
});
