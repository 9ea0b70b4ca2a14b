//! Model file bytes → parameters → runtime network → one evaluation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    std::fs::write(&path, data).unwrap();
    if let Ok(p) = mann_core::io::load_safetensors(&path)
        && let Ok(net) = mann_core::Mann::new(&p, mann_core::Precision::F32)
    {
        let c = net.config().clone();
        let (x, mut y, mut g) = (vec![0.1; c.inputs], vec![0.0; c.outputs], vec![0.0; c.experts]);
        let mut s = net.scratch();
        let _ = net.evaluate(&x, &mut y, &mut g, &mut s);
    }
});
