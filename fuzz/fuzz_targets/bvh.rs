//! BVH text → clip (resampled to 60 Hz and at its own rate), then labels and
//! features for clips on the MANN rig, as `mann labels`/`mann dataset` do.
#![no_main]
use libfuzzer_sys::fuzz_target;
use motion::{BvhImport, LabelledClip, Skeleton, parse_bvh};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for import in [BvhImport::mann_dog(), BvhImport { target_fps: None, ..BvhImport::default() }] {
        if let Ok(clip) = parse_bvh(&text, "fuzz.bvh", &import)
            && clip.skeleton.names == Skeleton::mann().names
        {
            let _ = LabelledClip::new(clip).features().row_frames();
        }
    }
});
