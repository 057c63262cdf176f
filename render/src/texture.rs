//! Base-colour textures: PNG and JPEG files or encoded bytes (images embedded in glTF/GLB files are
//! extracted by `posebench-scenes`, the crate that reads glTF).

use std::path::{Path, PathBuf};

/// An RGBA8 image.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbaImage {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Row-major RGBA8.
    pub pixels: Vec<u8>,
}

/// A texture that could not be decoded.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot decode texture: {problem}")]
pub struct TextureError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub problem: String,
}

fn err(path: &Path, problem: impl ToString) -> TextureError {
    TextureError { path: path.to_owned(), problem: problem.to_string() }
}

/// Decodes PNG bytes to RGBA8.
pub fn decode_png(bytes: &[u8], path: &Path) -> Result<RgbaImage, TextureError> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| err(path, e))?;
    let mut buf = vec![0; reader.output_buffer_size().ok_or_else(|| err(path, "image too large"))?];
    let info = reader.next_frame(&mut buf).map_err(|e| err(path, e))?;
    let (w, h) = (info.width, info.height);
    let n = (w * h) as usize;
    let pixels = match info.color_type {
        png::ColorType::Rgba => buf[..n * 4].to_vec(),
        png::ColorType::Rgb => buf[..n * 3].chunks(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
        png::ColorType::Grayscale => buf[..n].iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::GrayscaleAlpha => {
            buf[..n * 2].chunks(2).flat_map(|p| [p[0], p[0], p[0], p[1]]).collect()
        }
        png::ColorType::Indexed => return Err(err(path, "indexed PNG was not expanded")),
    };
    Ok(RgbaImage { width: w, height: h, pixels })
}

/// Decodes JPEG bytes to RGBA8.
pub fn decode_jpeg(bytes: &[u8], path: &Path) -> Result<RgbaImage, TextureError> {
    let mut d = jpeg_decoder::Decoder::new(std::io::Cursor::new(bytes));
    let data = d.decode().map_err(|e| err(path, e))?;
    let info = d.info().ok_or_else(|| err(path, "no JPEG header"))?;
    let pixels = match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 => data.chunks(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
        jpeg_decoder::PixelFormat::L8 => data.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        other => return Err(err(path, format!("unsupported JPEG pixel format {other:?}"))),
    };
    Ok(RgbaImage { width: u32::from(info.width), height: u32::from(info.height), pixels })
}

/// Decodes PNG or JPEG bytes (by signature); `path` only names the source in errors.
pub fn decode_any(bytes: &[u8], path: &Path) -> Result<RgbaImage, TextureError> {
    if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        decode_png(bytes, path)
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        decode_jpeg(bytes, path)
    } else {
        Err(err(path, "neither PNG nor JPEG"))
    }
}

/// Loads a PNG or JPEG file.
pub fn load_texture(path: &Path) -> Result<RgbaImage, TextureError> {
    let bytes = std::fs::read(path).map_err(|e| err(path, e))?;
    decode_any(&bytes, path)
}
