//! Heightmap PNG files: the documented mapping, round trips, and hostile files.

use std::path::Path;

use terrain::{BuiltIn, Terrain, TerrainError};

fn write_gray16(path: &Path, width: u32, height: u32, pixels: &[u16]) {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    let mut writer = encoder.write_header().unwrap();
    let data: Vec<u8> = pixels.iter().flat_map(|p| p.to_be_bytes()).collect();
    writer.write_image_data(&data).unwrap();
    writer.finish().unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// A PNG signature and IHDR claiming `width × height`, with no image data.
fn header_only(width: u32, height: u32, depth: u8, color: u8) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(width.to_be_bytes());
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([depth, color, 0, 0, 0]);
    let mut bytes = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    bytes.extend(13u32.to_be_bytes());
    bytes.extend(&ihdr);
    bytes.extend(crc32fast::hash(&ihdr).to_be_bytes());
    bytes
}

#[test]
fn pixels_map_to_the_documented_positions_and_heights() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.png");
    // 3 columns × 2 rows; pixel (i, j) = 1000·i + 30000·j.
    let pixels: Vec<u16> = (0..2).flat_map(|j| (0..3).map(move |i| 1000 * i + 30000 * j)).collect();
    write_gray16(&path, 3, 2, &pixels);
    let t = Terrain::load_png(&path, 10.0, 2.0).unwrap();
    assert_eq!((t.width(), t.depth(), t.extent_m()), (3, 2, 10.0));
    // Column 2 at x = −5 + 2·10/2 = 5, row 1 at z = −5 + 10 = 5.
    let p = t.sample_position(2, 1);
    assert_eq!((p.x, p.z), (5.0, 5.0));
    assert!((p.y - 32000.0 / 65535.0 * 2.0).abs() < 1e-6);
    assert!((t.height(0.0, -5.0) - 1000.0 / 65535.0 * 2.0).abs() < 1e-6, "column 1 at x = 0");
    // Outside the square the edge value holds.
    assert_eq!(t.height(-40.0, -40.0), 0.0);
}

#[test]
fn built_in_terrains_round_trip_through_png() {
    let dir = tempfile::tempdir().unwrap();
    for which in [BuiltIn::Hills, BuiltIn::Steps] {
        let t = Terrain::built_in(which);
        let path = dir.path().join(format!("{}.png", which.name()));
        let height_m = t.png_height_m();
        t.write_png(&path, height_m).unwrap();
        let back = Terrain::load_png(&path, t.extent_m(), height_m).unwrap();
        assert_eq!((back.width(), back.depth()), (t.width(), t.depth()));
        let worst = t.heights_m().iter().zip(back.heights_m()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        // Quantisation: half a step of height / 65535.
        assert!(worst <= 0.5 * height_m / 65535.0 + 1e-6, "{}: {worst} m", which.name());
        assert!(!dir.path().join(format!("{}.png.partial", which.name())).exists());
    }
}

fn load_err(bytes: &[u8], extent: f32, height: f32) -> TerrainError {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.png");
    std::fs::write(&path, bytes).unwrap();
    let err = Terrain::load_png(&path, extent, height).unwrap_err();
    assert!(err.to_string().contains("bad.png"), "the error names the file: {err}");
    err
}

#[test]
fn hostile_heightmaps_are_clear_errors() {
    // A header claiming 100 000 × 100 000 pixels: rejected before any allocation.
    let err = load_err(&header_only(100_000, 100_000, 16, 0), 10.0, 1.0);
    assert!(err.to_string().contains("at most 4097"), "{err}");
    // 8-bit grayscale and 16-bit RGB are not heightmaps.
    assert!(load_err(&header_only(64, 64, 8, 0), 10.0, 1.0).to_string().contains("16-bit grayscale"));
    assert!(load_err(&header_only(64, 64, 16, 2), 10.0, 1.0).to_string().contains("16-bit grayscale"));
    // Empty, truncated, not a PNG.
    load_err(b"", 10.0, 1.0);
    load_err(&header_only(64, 64, 16, 0), 10.0, 1.0);
    load_err(b"P5\n2 2\n65535\n", 10.0, 1.0);
    // A single pixel cannot span a square.
    assert!(load_err(&header_only(1, 1, 16, 0), 10.0, 1.0).to_string().contains("2 × 2"));
    // Non-positive or non-finite extent and height.
    for (extent, height) in [(0.0, 1.0), (-5.0, 1.0), (f32::NAN, 1.0), (10.0, 0.0), (10.0, f32::INFINITY)] {
        load_err(&header_only(64, 64, 16, 0), extent, height);
    }
}

#[test]
fn missing_file_and_unfit_heights_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.png");
    assert!(matches!(Terrain::load_png(&missing, 10.0, 1.0), Err(TerrainError::Io { .. })));
    let t = Terrain::built_in(BuiltIn::Hills);
    let err = t.write_png(&dir.path().join("low.png"), 0.5 * t.png_height_m()).unwrap_err();
    assert!(err.to_string().contains("do not fit"), "{err}");
}
