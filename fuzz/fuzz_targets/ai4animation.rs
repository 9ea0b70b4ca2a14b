//! An AI4Animation folder: the input is split into files by a length prefix
//! per file (u32 LE), in the order of `FILES`; absent files stay absent.
#![no_main]
use libfuzzer_sys::fuzz_target;

const FILES: [&str; 23] = [
    "Xmean.bin",
    "Xstd.bin",
    "Ymean.bin",
    "Ystd.bin",
    "wc0_w.bin",
    "wc0_b.bin",
    "wc1_w.bin",
    "wc1_b.bin",
    "wc2_w.bin",
    "wc2_b.bin",
    "cp0_a0.bin",
    "cp0_b0.bin",
    "cp1_a0.bin",
    "cp1_b0.bin",
    "cp2_a0.bin",
    "cp2_b0.bin",
    "cp0_a1.bin",
    "cp0_b1.bin",
    "cp1_a1.bin",
    "cp1_b1.bin",
    "cp2_a1.bin",
    "cp2_b1.bin",
    "shapes.json",
];

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let mut rest = data;
    for name in FILES {
        if rest.len() < 4 {
            break;
        }
        let n = (u32::from_le_bytes(rest[..4].try_into().unwrap()) as usize).min(rest.len() - 4);
        if n > 0 {
            std::fs::write(dir.path().join(name), &rest[4..4 + n]).unwrap();
        }
        rest = &rest[4 + n..];
    }
    let _ = mann_core::io::load_ai4animation(dir.path(), None);
    let _ = mann_core::io::load_ai4animation(dir.path(), Some(&[0, 3]));
});
