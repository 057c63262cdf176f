//! CI check of `report.html` in a real browser: given the PNG screenshot headless Chromium took of it,
//! fail unless the page really rendered — mostly light background, the table and text (dark pixels),
//! the charts' blue (#3b6fd4) and orange (#e8893a), and the inlined thumbnails (many distinct colours).
//!
//! `cargo run --release -p posebench --example check_screenshot -- SCREENSHOT.png`

use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: check_screenshot SCREENSHOT.png");
        return ExitCode::from(2);
    };
    let file = match std::fs::File::open(&path) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{path}: {e}");
            return ExitCode::from(2);
        }
    };
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let Ok(mut reader) = decoder.read_info() else {
        eprintln!("{path}: not a PNG");
        return ExitCode::from(2);
    };
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let Ok(info) = reader.next_frame(&mut buf) else {
        eprintln!("{path}: cannot decode");
        return ExitCode::from(2);
    };
    let channels = info.color_type.samples();
    let pixels: Vec<[u8; 3]> =
        buf[..info.buffer_size()].chunks(channels).map(|p| [p[0], p[1], p[2]]).collect();
    let n = pixels.len() as f64;
    let near = |p: &[u8; 3], c: [u8; 3]| p.iter().zip(c).all(|(a, b)| a.abs_diff(b) <= 12);
    let light = pixels.iter().filter(|p| p.iter().all(|&c| c > 230)).count() as f64 / n;
    let dark = pixels.iter().filter(|p| p.iter().all(|&c| c < 80)).count();
    let blue = pixels.iter().filter(|p| near(p, [0x3b, 0x6f, 0xd4])).count();
    let orange = pixels.iter().filter(|p| near(p, [0xe8, 0x89, 0x3a])).count();
    let mut colours = std::collections::BTreeSet::new();
    for p in &pixels {
        colours.insert([p[0] >> 3, p[1] >> 3, p[2] >> 3]);
    }
    println!(
        "{path}: {}×{}, {:.0} % light, {dark} dark px, {blue} chart-blue px, {orange} chart-orange px, {} colours",
        info.width,
        info.height,
        light * 100.0,
        colours.len()
    );
    let ok = light > 0.3 && dark > 2000 && blue > 300 && orange > 300 && colours.len() > 500;
    if ok {
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "the screenshot does not show the report (background, text, charts and thumbnails expected)"
        );
        ExitCode::from(1)
    }
}
