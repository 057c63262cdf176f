//! Surfaces: a procedural pattern per category, seeded per instance, and a finish that sets the
//! specular response. The patterns are evaluated in the fragment shader from object coordinates
//! (no UVs needed, so they dress procedural shapes and untextured real meshes alike); the colours
//! are chosen here, on the CPU, from the instance's seed.
//!
//! | pattern | what it draws (object frame: y up) |
//! |---|---|
//! | `Label` | a printed band around a round product (height band 20–85 %): a field colour, a logo disc, lines of "text" blocks and a barcode; cap and base in the body colour |
//! | `Print` | a printed box or carton: two-colour blocks per face, a title band, text lines, a logo, a barcode on one face |
//! | `Cardboard` | corrugated brown with fibre noise, packing tape along the top, a white shipping label with text lines and a barcode |
//! | `Wood` | grain rings along the long axis, with knots of noise |
//! | `Metal` | brushed: fine streaks along one axis |
//! | `Ceramic` | glaze with one or two rim bands in a second colour |
//! | `Plastic` | moulded plastic: the body colour with faint speckle and a darker seam band |
//! | `Organic` | produce, bread, fabric and plush: mottled two-tone noise and spots |
//! | `Tiles` | floor tiles with grout, two tones alternating |
//! | `Laminate` | walls, shelves, cabinets: faint fibre noise and panel lines |
//!
//! Finishes: matte (specular 0.04, exponent 8), glossy (0.5, 64), metal (0.9, 32, tinted by the body
//! colour), transparent (0.6, 96; the body drawn lighter). Ranges are in the shader's constants.

use posebench_core::Finish;

/// A procedural pattern (the shader's `pattern` switch; 0 is a plain colour).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Pattern {
    /// The base colour only (and the texture, when the item has one).
    #[default]
    Plain = 0,
    /// A printed label band on a round product.
    Label = 1,
    /// Printed faces of a box or carton.
    Print = 2,
    /// Shipping cardboard with tape and a label.
    Cardboard = 3,
    /// Wood grain.
    Wood = 4,
    /// Brushed metal.
    Metal = 5,
    /// Glazed ceramic with rim bands.
    Ceramic = 6,
    /// Moulded plastic.
    Plastic = 7,
    /// Produce, bread, fabric, plush.
    Organic = 8,
    /// Floor tiles.
    Tiles = 9,
    /// Laminate panels.
    Laminate = 10,
}

/// How an item's surface looks, beyond its base colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// The pattern.
    pub pattern: Pattern,
    /// The instance's seed (pattern layout).
    pub seed: u32,
    /// Specular response.
    pub finish: Finish,
    /// Second colour (label field, tape, grout, glaze band), linear RGB.
    pub color2: [f32; 3],
    /// Accent colour (text, logo, barcode ink), linear RGB.
    pub color3: [f32; 3],
}

impl Default for Surface {
    fn default() -> Self {
        Surface {
            pattern: Pattern::Plain,
            seed: 0,
            finish: Finish::Matte,
            color2: [0.0; 3],
            color3: [0.0; 3],
        }
    }
}

/// SplitMix64 step: a portable hash of a seed.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A saturated colour of hue `h` (0–1), saturation `s`, value `v`, as linear RGB.
pub fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// Hue, saturation and value of a linear RGB colour (the inverse of [`hsv`]).
pub fn to_hsv(c: [f32; 3]) -> (f32, f32, f32) {
    let (max, min) = (c[0].max(c[1]).max(c[2]), c[0].min(c[1]).min(c[2]));
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == c[0] {
        ((c[1] - c[2]) / d).rem_euclid(6.0) / 6.0
    } else if max == c[1] {
        ((c[2] - c[0]) / d + 2.0) / 6.0
    } else {
        ((c[0] - c[1]) / d + 4.0) / 6.0
    };
    (h, if max > 0.0 { d / max } else { 0.0 }, max)
}

impl Surface {
    /// The surface of an instance: `pattern` with colours drawn from `seed` (two instances of one
    /// category differ), the label field a hue away from the body, the ink dark or light against it.
    pub fn seeded(pattern: Pattern, finish: Finish, seed: u64, base: [f32; 3]) -> Self {
        let r = |k: u64| (mix(seed ^ k.wrapping_mul(0x51_7cc1_b727_220a)) >> 40) as f32 / (1u64 << 24) as f32;
        let (color2, color3) = match pattern {
            Pattern::Label | Pattern::Print => {
                let field = hsv(r(1), 0.55 + 0.4 * r(2), 0.55 + 0.4 * r(3));
                let ink = if r(4) < 0.6 { [0.04, 0.04, 0.05] } else { hsv(r(1) + 0.5, 0.8, 0.9) };
                (field, ink)
            }
            Pattern::Cardboard => {
                // Packing tape: brown half the time, else clear (lighter) or printed in a colour.
                let u = r(1);
                let tape = if u < 0.5 {
                    [0.55, 0.36, 0.16]
                } else if u < 0.75 {
                    [0.85, 0.8, 0.7]
                } else {
                    hsv(r(2), 0.75, 0.8)
                };
                (tape, [0.08, 0.08, 0.08])
            }
            Pattern::Wood => {
                let d = 0.55 + 0.15 * r(2);
                ([base[0] * d, base[1] * d, base[2] * d], [0.0; 3])
            }
            Pattern::Ceramic => (hsv(r(1), 0.6, 0.5 + 0.3 * r(2)), [0.0; 3]),
            Pattern::Organic => {
                // Patches a hue away from the body (an apple's yellow-green cheek, a lemon's green
                // end, a potato's earthy spots).
                let (h, sat, v) = to_hsv(base);
                let shift = (r(2) - 0.5) * 0.2;
                (
                    hsv(h + shift, (sat * 0.8 + 0.15).min(1.0), v * (0.7 + 0.25 * r(4))),
                    hsv(0.08 + 0.1 * r(3), 0.6, 0.35),
                )
            }
            Pattern::Tiles => {
                let d = 0.8 + 0.1 * r(2);
                ([base[0] * d, base[1] * d, base[2] * d], [0.75, 0.74, 0.7])
            }
            _ => ([base[0] * 0.7, base[1] * 0.7, base[2] * 0.7], [0.0; 3]),
        };
        Surface { pattern, seed: (mix(seed) >> 32) as u32, finish, color2, color3 }
    }
}

/// Above this chromaticity spread an object counts as multi-hued (twice the largest spread of any
/// object under the old flat colours, 0.015).
pub const MULTI_HUED_SPREAD: f64 = 0.03;

/// The chromaticity spread of instance `id` in a view: over its visible pixels that are not near
/// black (r + g + b ≥ 30), √(var r/(r+g+b) + var g/(r+g+b)). `None` under 100 such pixels.
pub fn chroma_spread(rgb_hxwx3: &[u8], instance_hxw: &[u32], id: u32) -> Option<f64> {
    let (mut n, mut sr, mut sg, mut srr, mut sgg) = (0usize, 0.0, 0.0, 0.0, 0.0);
    for (i, _) in instance_hxw.iter().enumerate().filter(|(_, v)| **v == id) {
        let p = &rgb_hxwx3[i * 3..i * 3 + 3];
        let sum = f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2]);
        if sum < 30.0 {
            continue;
        }
        let (r, g) = (f64::from(p[0]) / sum, f64::from(p[1]) / sum);
        n += 1;
        (sr, sg, srr, sgg) = (sr + r, sg + g, srr + r * r, sgg + g * g);
    }
    if n < 100 {
        return None;
    }
    let m = n as f64;
    let var = (srr / m - (sr / m).powi(2)).max(0.0) + (sgg / m - (sg / m).powi(2)).max(0.0);
    Some(var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_of_one_category_get_different_colours_and_a_seed_repeats() {
        let a = Surface::seeded(Pattern::Label, Finish::Metal, 1, [0.5; 3]);
        let b = Surface::seeded(Pattern::Label, Finish::Metal, 2, [0.5; 3]);
        assert_ne!(a.color2, b.color2);
        assert_ne!(a.seed, b.seed);
        assert_eq!(a, Surface::seeded(Pattern::Label, Finish::Metal, 1, [0.5; 3]));
        for c in a.color2.iter().chain(&a.color3) {
            assert!((0.0..=1.0).contains(c));
        }
        assert_eq!(hsv(0.0, 1.0, 1.0), [1.0, 0.0, 0.0]);
        let (h, s, v) = to_hsv([0.2, 0.6, 0.4]);
        let back = hsv(h, s, v);
        assert!(back.iter().zip([0.2, 0.6, 0.4]).all(|(a, b)| (a - b).abs() < 1e-5), "{back:?}");
    }

    #[test]
    fn a_flat_colour_has_no_spread_and_two_hues_have_much() {
        let ids = vec![1u32; 400];
        let flat: Vec<u8> = (0..400).flat_map(|i| [100 + (i % 3) as u8, 60, 40]).collect();
        assert!(chroma_spread(&flat, &ids, 1).unwrap() < 0.01);
        let two: Vec<u8> =
            (0..400).flat_map(|i| if i % 2 == 0 { [200, 40, 40] } else { [40, 40, 200] }).collect();
        assert!(chroma_spread(&two, &ids, 1).unwrap() > 0.2);
        assert_eq!(chroma_spread(&two, &ids, 2), None);
    }
}
