//! Raw float32 rows (first byte: the row width) as `mann predict` reads them.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&dims, body)) = data.split_first() else { return };
    let _ = mann_core::io::rows_from_le(body, dims as usize, std::path::Path::new("rows.bin"));
});
