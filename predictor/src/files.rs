//! Image and array files: RGB PNG, 8- and 16-bit PNG (depth in mm as BOP expects, instance ids,
//! masks), and NumPy `.npy` (f32 depth in metres). Written atomically (temporary name, then rename).
//! Used by the external-process protocol and by the harness's scene and export files.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (same-directory temporary file, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn png_bytes(
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> std::io::Result<Vec<u8>> {
    png_bytes_filtered(w, h, color, depth, data, None)
}

/// `filter`: `None` for the encoder's adaptive choice per row.
fn png_bytes_filtered(
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
    filter: Option<png::Filter>,
) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(color);
        e.set_depth(depth);
        e.set_compression(png::Compression::Fast);
        if let Some(f) = filter {
            e.set_filter(f);
        }
        let mut writer = e.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(data).map_err(std::io::Error::other)?;
    }
    Ok(out)
}

/// An RGB8 image encoded as PNG.
pub fn rgb_png_bytes(w: u32, h: u32, rgb: &[u8]) -> std::io::Result<Vec<u8>> {
    png_bytes(w, h, png::ColorType::Rgb, png::BitDepth::Eight, rgb)
}

/// Writes an RGB8 PNG.
pub fn write_rgb_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> std::io::Result<()> {
    write_atomic(path, &png_bytes(w, h, png::ColorType::Rgb, png::BitDepth::Eight, rgb)?)
}

/// Writes a 16-bit greyscale PNG (big-endian samples, as PNG requires).
pub fn write_u16_png(path: &Path, w: u32, h: u32, values: &[u16]) -> std::io::Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    write_atomic(path, &png_bytes(w, h, png::ColorType::Grayscale, png::BitDepth::Sixteen, &bytes)?)
}

/// Writes an 8-bit greyscale PNG (a mask: 255 inside, 0 outside).
pub fn write_mask_png(path: &Path, w: u32, h: u32, mask: &[bool]) -> std::io::Result<()> {
    let bytes: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    write_atomic(path, &png_bytes(w, h, png::ColorType::Grayscale, png::BitDepth::Eight, &bytes)?)
}

/// Writes the RGB8 PNG of a protocol frame: the `Up` filter on every row, so that a reader without
/// a PNG library (the Python SDK's numpy decoder) undoes it with one vector addition per row.
pub fn write_frame_rgb_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> std::io::Result<()> {
    let bytes =
        png_bytes_filtered(w, h, png::ColorType::Rgb, png::BitDepth::Eight, rgb, Some(png::Filter::Up))?;
    write_atomic(path, &bytes)
}

/// Writes the 8-bit mask PNG of a protocol frame (255 inside), `Up`-filtered like
/// [`write_frame_rgb_png`].
pub fn write_frame_mask_png(path: &Path, w: u32, h: u32, mask: &[bool]) -> std::io::Result<()> {
    let bytes: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    let png = png_bytes_filtered(
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &bytes,
        Some(png::Filter::Up),
    )?;
    write_atomic(path, &png)
}

/// Depth in metres → BOP's 16-bit millimetres (0 = no data; saturates at 65.535 m).
pub fn depth_to_mm(depth_m: &[f32]) -> Vec<u16> {
    depth_m
        .iter()
        .map(|&d| if d > 0.0 { (f64::from(d) * 1000.0).round().min(65535.0) as u16 } else { 0 })
        .collect()
}

/// Writes a little-endian f32 array of shape `(h, w)` as NumPy `.npy` (format 1.0).
pub fn write_npy_f32(path: &Path, h: usize, w: usize, values: &[f32]) -> std::io::Result<()> {
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    // Pad so that magic (6) + version (2) + length (2) + header + newline is a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + values.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    write_atomic(path, &out)
}

/// A single-part, scan-line, uncompressed OpenEXR image of 32-bit float channels (`(name, values)`,
/// each `w·h` values in row-major order). Readers: OpenCV (`cv2.imread(…, IMREAD_ANYDEPTH)`, as
/// cutoop does), OpenEXR, Blender. A single channel named `Y` reads as a greyscale image.
pub fn exr_f32_bytes(w: u32, h: u32, channels: &[(&str, &[f32])]) -> std::io::Result<Vec<u8>> {
    let n = (w as usize) * (h as usize);
    if let Some((name, _)) = channels.iter().find(|(_, v)| v.len() != n) {
        return Err(std::io::Error::other(format!("EXR channel {name}: expected {n} values")));
    }
    let mut sorted: Vec<&(&str, &[f32])> = channels.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(b.0));
    let mut out = Vec::new();
    out.extend_from_slice(&[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0]);
    let attr = |out: &mut Vec<u8>, name: &str, kind: &str, value: &[u8]| {
        out.extend_from_slice(name.as_bytes());
        out.push(0);
        out.extend_from_slice(kind.as_bytes());
        out.push(0);
        out.extend_from_slice(&(value.len() as i32).to_le_bytes());
        out.extend_from_slice(value);
    };
    let mut chlist = Vec::new();
    for (name, _) in &sorted {
        chlist.extend_from_slice(name.as_bytes());
        chlist.push(0);
        chlist.extend_from_slice(&2i32.to_le_bytes()); // FLOAT
        chlist.extend_from_slice(&[0, 0, 0, 0]); // pLinear, reserved
        chlist.extend_from_slice(&1i32.to_le_bytes());
        chlist.extend_from_slice(&1i32.to_le_bytes());
    }
    chlist.push(0);
    let window: Vec<u8> =
        [0i32, 0, w as i32 - 1, h as i32 - 1].iter().flat_map(|v| v.to_le_bytes()).collect();
    attr(&mut out, "channels", "chlist", &chlist);
    attr(&mut out, "compression", "compression", &[0]);
    attr(&mut out, "dataWindow", "box2i", &window);
    attr(&mut out, "displayWindow", "box2i", &window);
    attr(&mut out, "lineOrder", "lineOrder", &[0]);
    attr(&mut out, "pixelAspectRatio", "float", &1.0f32.to_le_bytes());
    attr(&mut out, "screenWindowCenter", "v2f", &[0u8; 8]);
    attr(&mut out, "screenWindowWidth", "float", &1.0f32.to_le_bytes());
    out.push(0);
    let line_bytes = (w as usize) * 4 * sorted.len();
    let table_start = out.len();
    let first_block = table_start + 8 * h as usize;
    for y in 0..h as usize {
        let offset = (first_block + y * (8 + line_bytes)) as u64;
        out.extend_from_slice(&offset.to_le_bytes());
    }
    for y in 0..h as usize {
        out.extend_from_slice(&(y as i32).to_le_bytes());
        out.extend_from_slice(&(line_bytes as i32).to_le_bytes());
        for (_, values) in &sorted {
            for v in &values[y * w as usize..(y + 1) * w as usize] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// Writes a one-channel (`Y`) float EXR.
pub fn write_exr_f32(path: &Path, w: u32, h: u32, values: &[f32]) -> std::io::Result<()> {
    write_atomic(path, &exr_f32_bytes(w, h, &[("Y", values)])?)
}
