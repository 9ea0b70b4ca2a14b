//! 16-bit grayscale PNG heightmaps.
//!
//! Mapping (fixed, see docs/terrain.md): the image covers a square of side
//! `extent` metres centred at the world origin; column `i` of a `W`-pixel
//! image is at `x = −extent/2 + i·extent/(W−1)`, row `j` of an `H`-pixel
//! image at `z = −extent/2 + j·extent/(H−1)`; the height is
//! `pixel / 65535 × height_m`.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::{Terrain, check_positive, check_size};

/// The largest heightmap side accepted, in pixels: 4097² samples are 67 MB
/// of heights, and at the finest useful spacing (1 cm) still a 41 m square.
pub const MAX_SIDE: usize = 4097;

/// What went wrong with a terrain or its heightmap file.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a readable PNG: {source}", path.display())]
    Decode {
        path: PathBuf,
        #[source]
        source: png::DecodingError,
    },
    #[error("{}: cannot write the PNG: {source}", path.display())]
    Encode {
        path: PathBuf,
        #[source]
        source: png::EncodingError,
    },
    #[error("{}: {what}", path.display())]
    Format { path: PathBuf, what: String },
    #[error("terrain: {what}")]
    Invalid { what: String },
}

impl Terrain {
    /// Loads a 16-bit grayscale PNG heightmap covering `extent_m` × `extent_m`
    /// with `height_m` for pixel value 65535.
    ///
    /// The header is checked (size, bit depth, colour type) before any pixel
    /// buffer is allocated, so a header that claims 100 000² pixels is an
    /// error, not an allocation.
    pub fn load_png(path: &Path, extent_m: f32, height_m: f32) -> Result<Self, TerrainError> {
        let format = |what: String| TerrainError::Format { path: path.to_path_buf(), what };
        check_positive("extent", extent_m).map_err(format)?;
        check_positive("height", height_m).map_err(format)?;
        let file = File::open(path).map_err(|source| TerrainError::Io { path: path.to_path_buf(), source })?;
        let decode = |source| TerrainError::Decode { path: path.to_path_buf(), source };
        // Row buffers and metadata only; the image itself is checked by size below.
        let limits = png::Limits { bytes: 64 << 20 };
        let mut decoder = png::Decoder::new_with_limits(BufReader::new(file), limits);
        let header = decoder.read_header_info().map_err(decode)?;
        let (width, depth) = (header.width as usize, header.height as usize);
        check_size(width, depth).map_err(|w| format(format!("{w} (the image is {width} × {depth} pixels)")))?;
        if header.bit_depth != png::BitDepth::Sixteen || header.color_type != png::ColorType::Grayscale {
            return Err(format(format!(
                "expected a 16-bit grayscale heightmap, found {:?} at {} bits",
                header.color_type, header.bit_depth as u8
            )));
        }
        let mut reader = decoder.read_info().map_err(decode)?;
        let size = reader.output_buffer_size().ok_or_else(|| format("image too large".to_string()))?;
        if size != width * depth * 2 {
            return Err(format(format!("unexpected decoded size {size} bytes for {width} × {depth} × 16 bit")));
        }
        let mut buffer = vec![0u8; size];
        reader.next_frame(&mut buffer).map_err(decode)?;
        let scale = height_m / 65535.0;
        let heights_m = buffer.chunks_exact(2).map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) * scale).collect();
        Ok(Self { width, depth, extent_m, heights_m })
    }

    /// Writes the terrain as a 16-bit grayscale PNG with `height_m` for
    /// pixel value 65535 (atomically: a temporary file renamed into place).
    /// Every height must lie in `[0, height_m]`; see [`Terrain::png_height_m`].
    pub fn write_png(&self, path: &Path, height_m: f32) -> Result<(), TerrainError> {
        let format = |what: String| TerrainError::Format { path: path.to_path_buf(), what };
        check_positive("height", height_m).map_err(format)?;
        let (lo, hi) = self.height_range_m();
        if lo < 0.0 || hi > height_m * (1.0 + 1e-6) {
            return Err(format(format!(
                "heights from {lo} to {hi} m do not fit a PNG of 0 to {height_m} m (pixel / 65535 × height)"
            )));
        }
        let io = |source| TerrainError::Io { path: path.to_path_buf(), source };
        let encode = |source| TerrainError::Encode { path: path.to_path_buf(), source };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".partial");
        let tmp = PathBuf::from(tmp);
        let mut png_bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut png_bytes, self.width as u32, self.depth as u32);
            encoder.set_color(png::ColorType::Grayscale);
            encoder.set_depth(png::BitDepth::Sixteen);
            let mut writer = encoder.write_header().map_err(encode)?;
            let data: Vec<u8> = self
                .heights_m
                .iter()
                .flat_map(|&h| ((h / height_m * 65535.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes())
                .collect();
            writer.write_image_data(&data).map_err(encode)?;
            writer.finish().map_err(encode)?;
        }
        std::fs::write(&tmp, &png_bytes).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// The `height_m` to write this terrain's PNG with: its highest sample
    /// (at least 1 mm, so a flat terrain still has a valid scale).
    pub fn png_height_m(&self) -> f32 {
        self.height_range_m().1.max(0.001)
    }
}
