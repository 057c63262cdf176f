// posebench renderer. Camera frame: OpenCV (x right, y down, z forward). Outputs: shaded colour;
// instance id and linear z-depth as f32 bits in one Rg32Uint target (portable: R32Float is not
// renderable on GL); NOCS when asked for (`fs`; `fs_no_nocs` without it). A depth prepass through
// the same vertex shader lets the main pass shade each pixel once (depth test "equal").
// Surfaces: a procedural pattern per item from object coordinates (render/src/material.rs), a
// finish (Blinn-Phong specular), and the key light's shadow map sampled with bilinear PCF, one tap
// per pixel ordered over each 2×2 pixel block.

struct Camera {
    proj: mat4x4<f32>,
    key_dir: vec4<f32>,
    key_rgb: vec4<f32>,
    fill_dir: vec4<f32>,
    fill_rgb: vec4<f32>,
    ambient_rgb: vec4<f32>,
    // Light clip from camera (the shadow map's orthographic projection), and x: 1 / map size,
    // y: 1 when shadows are on, z: depth bias.
    light_from_camera: mat4x4<f32>,
    shadow: vec4<f32>,
};

struct Object {
    camera_from_object: mat4x4<f32>,
    color: vec4<f32>,
    inv_size: vec4<f32>,
    // x: instance id, y: unused (texturing is the pipeline's TEXTURED), z: pattern (the pipeline's
    // PATTERN), w: seed.
    ids: vec4<u32>,
    // Clip-space crop (sx, sy, ox, oy): clip.xy · s + o · clip.w. Identity (1, 1, 0, 0) in the main
    // pass; in the amodal atlas it maps the object's image rectangle onto its atlas cell.
    crop: vec4<f32>,
    // rgb: second colour; w: finish (0 matte, 1 glossy, 2 metal, 3 transparent).
    color2: vec4<f32>,
    // rgb: accent colour.
    color3: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_samp: sampler_comparison;
@group(1) @binding(0) var<uniform> obj: Object;
@group(2) @binding(0) var tex: texture_2d<f32>;
@group(2) @binding(1) var samp: sampler;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) nrm: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

struct VOut {
    // Invariant: the depth prepass and the main pass must compute bit-identical depths.
    @builtin(position) @invariant clip: vec4<f32>,
    @location(0) p_cam: vec3<f32>,
    @location(1) n_cam: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) nocs: vec3<f32>,
    @location(4) p_obj: vec3<f32>,
    @location(5) n_obj: vec3<f32>,
};

@vertex
fn vs(v: VIn) -> VOut {
    var o: VOut;
    let p = obj.camera_from_object * vec4<f32>(v.pos, 1.0);
    o.p_cam = p.xyz;
    let c = cam.proj * vec4<f32>(p.xyz, 1.0);
    o.clip = vec4<f32>(c.xy * obj.crop.xy + obj.crop.zw * c.w, c.z, c.w);
    o.n_cam = (obj.camera_from_object * vec4<f32>(v.nrm, 0.0)).xyz;
    o.uv = v.uv;
    o.nocs = v.pos * obj.inv_size.xyz + vec3<f32>(0.5);
    o.p_obj = v.pos;
    o.n_obj = v.nrm;
    return o;
}

// The shadow pass: depth only, from the key light (cam.proj is the light's clip from camera there).
@vertex
fn vs_shadow(v: VIn) -> @builtin(position) vec4<f32> {
    let p = obj.camera_from_object * vec4<f32>(v.pos, 1.0);
    return cam.light_from_camera * vec4<f32>(p.xyz, 1.0);
}

// ---- hashing and noise (integer hashes: identical on every adapter; one hash per value, since
// the shader runs on a CPU under lavapipe and every operation per pixel counts) ----

fn hash_u(x: u32) -> u32 {
    var h = x * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    return (h >> 22u) ^ h;
}

fn unit(h: u32) -> f32 {
    return f32(h >> 8u) / 16777215.0;
}

fn rnd(a: u32, b: u32) -> f32 {
    return unit(hash_u(a * 2654435761u ^ b * 2246822519u ^ obj.ids.w));
}

fn cell_rnd(c: vec2<i32>, salt: u32) -> f32 {
    return unit(hash_u(bitcast<u32>(c.x) * 73856093u ^ bitcast<u32>(c.y) * 19349663u ^ salt * 83492791u ^ obj.ids.w));
}

fn vnoise(p: vec2<f32>, salt: u32) -> f32 {
    let i = vec2<i32>(floor(p));
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = cell_rnd(i, salt);
    let b = cell_rnd(i + vec2<i32>(1, 0), salt);
    let c = cell_rnd(i + vec2<i32>(0, 1), salt);
    let d = cell_rnd(i + vec2<i32>(1, 1), salt);
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

fn fbm(p: vec2<f32>, salt: u32) -> f32 {
    return 0.65 * vnoise(p, salt) + 0.35 * vnoise(p * 2.03, salt + 1u);
}

// Rows of "text": blocks of ink along u within lines of v; `density` of ink per block.
fn text_lines(u: f32, v: f32, lines: f32, salt: u32) -> f32 {
    let row = floor(v * lines);
    let in_row = fract(v * lines);
    if (in_row < 0.25 || in_row > 0.75) {
        return 0.0;
    }
    let words = floor(u * 38.0);
    let on = cell_rnd(vec2<i32>(i32(words), i32(row)), salt) < 0.7;
    let gap = fract(u * 38.0) > 0.85;
    return select(0.0, 1.0, on && !gap);
}

fn barcode(u: f32, salt: u32) -> f32 {
    let bar = floor(u * 60.0);
    return select(0.0, 1.0, cell_rnd(vec2<i32>(i32(bar), 7), salt) < 0.5);
}

// The face coordinates of a box at object point p with normal n (q: p normalised to [0, 1]³).
fn face_uv(q: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let a = abs(n);
    if (a.x >= a.y && a.x >= a.z) {
        return vec3<f32>(q.z, q.y, select(0.0, 1.0, n.x > 0.0));
    }
    if (a.z >= a.y) {
        return vec3<f32>(q.x, q.y, select(2.0, 3.0, n.z > 0.0));
    }
    return vec3<f32>(q.x, q.z, select(4.0, 5.0, n.y > 0.0));
}

struct Shade {
    albedo: vec3<f32>,
    // Multiplier on the specular strength (paper and labels are duller than the body).
    spec: f32,
};

// The pattern of the pipeline: one main pipeline per pattern (created on first use), so that each
// compiled shader holds only its own pattern's code. lavapipe evaluates a uniform switch's untaken
// arms too, which made every pixel pay for every pattern.
override PATTERN: u32 = 0u;
// Whether the item samples its base texture (a pipeline constant for the same reason).
override TEXTURED: bool = false;

fn pattern(base: vec3<f32>, p: vec3<f32>, q: vec3<f32>, n: vec3<f32>) -> Shade {
    let kind = PATTERN;
    let c2 = obj.color2.rgb;
    let c3 = obj.color3.rgb;
    var s: Shade;
    s.albedo = base;
    s.spec = 1.0;
    if (kind == 1u) {
        // Label band around y: cylindrical u, height v.
        let u = atan2(p.z, p.x) / 6.2831853 + 0.5;
        let v = q.y;
        let lo = 0.2 + 0.15 * rnd(1u, 11u);
        let hi = 0.65 + 0.2 * rnd(2u, 11u);
        if (v > lo && v < hi) {
            let t = (v - lo) / (hi - lo);
            var col = c2;
            // A second band of the field, lighter.
            if (t > 0.7 && t < 0.85) {
                col = mix(c2, vec3<f32>(1.0), 0.55);
            }
            // Logo disc.
            let lu = 0.25 + 0.3 * rnd(3u, 11u);
            let d = length(vec2<f32>((u - lu) * 3.2, (t - 0.45) * 1.0));
            if (d < 0.18) {
                col = mix(c3, vec3<f32>(1.0) - c2, 0.5);
            }
            // Text lines on the back half, barcode near the bottom.
            let ink = text_lines(fract(u + 0.5), t, 9.0, 21u) * select(0.0, 1.0, u > 0.55 && u < 0.95 && t < 0.65);
            col = mix(col, c3, ink);
            if (u > 0.05 && u < 0.15 && t < 0.3 && t > 0.05) {
                col = mix(vec3<f32>(0.95), vec3<f32>(0.02), barcode((u - 0.05) * 10.0, 31u));
            }
            s.albedo = col;
            s.spec = 0.35;
        }
        return s;
    }
    if (kind == 2u) {
        // Printed box faces.
        let f = face_uv(q, n);
        let u = f.x;
        let v = f.y;
        let salt = u32(f.z) + 40u;
        var col = mix(base, c2, step(0.5 + 0.3 * (rnd(salt, 1u) - 0.5), v));
        // Title band.
        if (v > 0.68 && v < 0.82) {
            col = mix(vec3<f32>(0.97), c3, text_lines(u * 0.6, (v - 0.68) / 0.14, 1.0, salt));
        }
        // Logo and picture block.
        let d = length(vec2<f32>(u - 0.3 - 0.4 * rnd(salt, 2u), v - 0.4));
        if (d < 0.14) {
            col = mix(c3, c2, 0.3 + 0.4 * fbm(vec2<f32>(u, v) * 12.0, salt));
        }
        // Small print near the bottom, a barcode on one face.
        col = mix(col, c3, 0.8 * text_lines(u, v * 4.0, 5.0, salt + 3u) * select(0.0, 1.0, v < 0.22 && u > 0.1 && u < 0.9));
        if (f.z == 2.0 && u > 0.62 && u < 0.88 && v > 0.04 && v < 0.16) {
            col = mix(vec3<f32>(0.96), vec3<f32>(0.02), barcode((u - 0.62) * 4.0, salt));
        }
        s.albedo = col;
        s.spec = 0.5;
        return s;
    }
    if (kind == 3u) {
        // Cardboard: fibres, tape along the top (y up) centre, a shipping label on one side.
        let f = face_uv(q, n);
        var col = base * (0.85 + 0.25 * fbm(vec2<f32>(f.x * 40.0, f.y * 6.0), 50u));
        let tape_w = 0.12 + 0.06 * rnd(5u, 51u);
        let on_top = f.z == 5.0;
        if ((on_top && abs(f.x - 0.5) < tape_w * 0.5) || (!on_top && f.z >= 2.0 && abs(f.x - 0.5) < tape_w * 0.5 && f.y > 0.82)) {
            col = mix(col, c2, 0.65);
        }
        // The shipping label: on the top (+y) and the front (−z) face.
        if (f.z == 5.0 || f.z == 2.0) {
            let lx = 0.12 + 0.3 * rnd(7u + u32(f.z), 51u);
            let ly = 0.15 + 0.3 * rnd(8u + u32(f.z), 51u);
            if (f.x > lx && f.x < lx + 0.42 && f.y > ly && f.y < ly + 0.34) {
                let lu = (f.x - lx) / 0.42;
                let lv = (f.y - ly) / 0.34;
                col = vec3<f32>(0.93, 0.93, 0.9);
                // A coloured carrier band across the label's top.
                if (lv > 0.8) {
                    col = c2 * 0.5 + vec3<f32>(0.5, 0.1, 0.1) * rnd(9u, 51u);
                }
                col = mix(col, c3, text_lines(lu, lv, 6.0, 52u) * select(0.0, 1.0, lv > 0.35 && lv < 0.8));
                if (lv < 0.3 && lu > 0.08 && lu < 0.92) {
                    col = mix(col, vec3<f32>(0.02), barcode(lu, 53u));
                }
            }
        }
        s.albedo = col;
        s.spec = 0.2;
        return s;
    }
    if (kind == 4u) {
        // Wood: rings around the longest-ish axis (x for boards and fixtures), noisy.
        let r = length(p.yz) * 90.0 + vnoise(p.xy * 6.0, 60u) * 4.0 + p.x * 2.0;
        let ring = 0.5 + 0.5 * sin(r);
        let grain = vnoise(vec2<f32>(p.x * 8.0, (p.y + p.z) * 160.0), 61u);
        s.albedo = mix(c2, base, 0.35 + 0.45 * ring) * (0.85 + 0.3 * grain);
        s.spec = 0.4;
        return s;
    }
    if (kind == 5u) {
        // Brushed metal: streaks along x.
        let streak = vnoise(vec2<f32>(p.x * 8.0, (p.y + p.z) * 900.0), 70u);
        s.albedo = base * (0.8 + 0.35 * streak);
        return s;
    }
    if (kind == 6u) {
        // Glazed ceramic: rim bands near the top in a second colour, faint glaze noise.
        let v = q.y;
        let b1 = 0.88 + 0.05 * rnd(1u, 80u);
        var col = base * (0.95 + 0.08 * vnoise(p.xz * 40.0, 81u));
        if (abs(v - b1) < 0.025 || (rnd(2u, 80u) < 0.5 && abs(v - b1 + 0.08) < 0.012)) {
            col = c2;
        }
        s.albedo = col;
        return s;
    }
    if (kind == 7u) {
        // Moulded plastic: faint speckle, a darker seam band at mid height.
        var col = base * (0.92 + 0.12 * vnoise(p.xz * 120.0 + p.y * 50.0, 90u));
        if (abs(q.y - 0.5) < 0.01) {
            col = col * 0.7;
        }
        s.albedo = col;
        return s;
    }
    if (kind == 8u) {
        // Organic: mottled two tones and spots.
        let m = fbm(vec2<f32>(p.x + p.z, p.y) * 25.0, 100u);
        var col = mix(base, c2, smoothstep(0.35, 0.75, m));
        let spots = vnoise(vec2<f32>(p.x - p.z, p.y + p.x) * 120.0, 101u);
        col = mix(col, c3, smoothstep(0.8, 0.9, spots) * 0.6);
        s.albedo = col;
        s.spec = 0.6;
        return s;
    }
    if (kind == 9u) {
        // Floor tiles of 30 cm with 4 mm grout, alternating tones, faint noise.
        let t = p.xy / 0.3;
        let i = floor(t);
        let f = fract(t);
        let grout = min(min(f.x, 1.0 - f.x), min(f.y, 1.0 - f.y)) < 0.013;
        let alt = (i32(i.x) + i32(i.y)) % 2 == 0;
        var col = select(c2, base, alt) * (0.9 + 0.08 * cell_rnd(vec2<i32>(i), 111u) + 0.08 * vnoise(p.xy * 9.0, 110u));
        if (grout) {
            col = c3;
        }
        s.albedo = col;
        s.spec = 0.5;
        return s;
    }
    if (kind == 10u) {
        // Laminate: fibre noise and a panel line every 40 cm.
        var col = base * (0.9 + 0.15 * vnoise(vec2<f32>(p.x * 30.0, (p.y + p.z) * 3.0), 120u));
        if (fract((p.x + p.y) / 0.4) < 0.01) {
            col = col * 0.75;
        }
        s.albedo = col;
        s.spec = 0.3;
        return s;
    }
    return s;
}

// Fraction of the key light reaching a camera-frame point (1 without shadows): one bilinear
// comparison tap (a 2×2-texel PCF in itself) at ±¾ texel in x and y, the sign of each chosen by
// the pixel's parity, so that each 2×2 block of pixels takes the four taps of a 4×4-texel soft
// edge (the colour sensor's blur then mixes them). Three taps fewer per pixel: the shadow lookup
// was a quarter of the render's time on llvmpipe (reports/render-bench.md).
fn key_visibility(p_cam: vec3<f32>, pixel: vec2<f32>) -> f32 {
    if (cam.shadow.y < 0.5) {
        return 1.0;
    }
    let lc = cam.light_from_camera * vec4<f32>(p_cam, 1.0);
    let uv = vec2<f32>(lc.x * 0.5 + 0.5, 0.5 - lc.y * 0.5);
    if (uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0 || lc.z > 1.0) {
        return 1.0;
    }
    let o = cam.shadow.x * 0.75;
    let z = lc.z - cam.shadow.z;
    let side = select(vec2<f32>(-o), vec2<f32>(o), (vec2<u32>(pixel) & vec2<u32>(1u)) == vec2<u32>(1u));
    return textureSampleCompareLevel(shadow_map, shadow_samp, uv + side, z);
}

struct FOut {
    @location(0) color: vec4<f32>,
    // x: instance id, y: linear z-depth as f32 bits.
    @location(1) id_depth: vec2<u32>,
    @location(2) nocs: vec4<f32>,
};

// The main pass without the NOCS target (what a run renders).
struct FOutNoNocs {
    @location(0) color: vec4<f32>,
    @location(1) id_depth: vec2<u32>,
};

@fragment
fn fs(i: VOut) -> FOut {
    return shade(i);
}

@fragment
fn fs_no_nocs(i: VOut) -> FOutNoNocs {
    let o = shade(i);
    return FOutNoNocs(o.color, o.id_depth);
}

fn shade(i: VOut) -> FOut {
    var n = normalize(i.n_cam);
    // Shade both sides (thin shells, open meshes): face the normal towards the camera.
    if (dot(n, i.p_cam) > 0.0) {
        n = -n;
    }
    var base = obj.color.rgb;
    if (TEXTURED) {
        base = base * textureSample(tex, samp, i.uv).rgb;
    }
    let shade = pattern(base, i.p_obj, i.nocs, normalize(i.n_obj));
    let finish = u32(obj.color2.w);
    var ks = 0.04;
    var shin = 8.0;
    var albedo = shade.albedo;
    if (finish == 1u) {
        ks = 0.5;
        shin = 64.0;
    } else if (finish == 2u) {
        ks = 0.9;
        shin = 32.0;
    } else if (finish == 3u) {
        ks = 0.6;
        shin = 96.0;
        albedo = mix(albedo, vec3<f32>(0.85, 0.9, 0.92), 0.5);
    }
    ks = ks * shade.spec;
    let to_eye = -normalize(i.p_cam);
    let l_key = -cam.key_dir.xyz;
    let l_fill = -cam.fill_dir.xyz;
    let vis = key_visibility(i.p_cam + n * 0.002, i.clip.xy);
    let diffuse = cam.ambient_rgb.rgb
        + cam.key_rgb.rgb * max(dot(n, l_key), 0.0) * vis
        + cam.fill_rgb.rgb * max(dot(n, l_fill), 0.0);
    let h = normalize(l_key + to_eye);
    var spec_rgb = cam.key_rgb.rgb * pow(max(dot(n, h), 0.0), shin) * ks * vis * step(0.0, dot(n, l_key));
    if (finish == 2u) {
        spec_rgb = spec_rgb * (0.4 + 0.6 * albedo);
    }
    var o: FOut;
    o.color = vec4<f32>(clamp(albedo * diffuse + spec_rgb, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    o.id_depth = vec2<u32>(obj.ids.x, bitcast<u32>(i.p_cam.z));
    o.nocs = vec4<f32>(clamp(i.nocs, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    return o;
}

@fragment
fn fs_id(i: VOut) -> @location(0) u32 {
    return obj.ids.x;
}
