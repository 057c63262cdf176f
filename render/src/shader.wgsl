// posebench renderer. Camera frame: OpenCV (x right, y down, z forward). Outputs: shaded colour,
// instance id, linear z-depth as f32 bits (portable: R32Float is not renderable on GL), NOCS.

struct Camera {
    proj: mat4x4<f32>,
    key_dir: vec4<f32>,
    key_rgb: vec4<f32>,
    fill_dir: vec4<f32>,
    fill_rgb: vec4<f32>,
    ambient_rgb: vec4<f32>,
};

struct Object {
    camera_from_object: mat4x4<f32>,
    color: vec4<f32>,
    inv_size: vec4<f32>,
    // x: instance id, y: 1 when textured.
    ids: vec4<u32>,
    // Clip-space crop (sx, sy, ox, oy): clip.xy · s + o · clip.w. Identity (1, 1, 0, 0) in the main
    // pass; in the amodal atlas it maps the object's image rectangle onto its atlas cell.
    crop: vec4<f32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;
@group(1) @binding(0) var<uniform> obj: Object;
@group(2) @binding(0) var tex: texture_2d<f32>;
@group(2) @binding(1) var samp: sampler;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) nrm: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p_cam: vec3<f32>,
    @location(1) n_cam: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) nocs: vec3<f32>,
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
    return o;
}

struct FOut {
    @location(0) color: vec4<f32>,
    @location(1) id: u32,
    @location(2) depth_bits: u32,
    @location(3) nocs: vec4<f32>,
};

@fragment
fn fs(i: VOut) -> FOut {
    let sampled = textureSample(tex, samp, i.uv);
    var n = normalize(i.n_cam);
    // Shade both sides (thin shells, open meshes): face the normal towards the camera.
    if (dot(n, i.p_cam) > 0.0) {
        n = -n;
    }
    var base = obj.color;
    if (obj.ids.y == 1u) {
        base = base * sampled;
    }
    let lit = cam.ambient_rgb.rgb
        + cam.key_rgb.rgb * max(dot(n, -cam.key_dir.xyz), 0.0)
        + cam.fill_rgb.rgb * max(dot(n, -cam.fill_dir.xyz), 0.0);
    var o: FOut;
    o.color = vec4<f32>(clamp(base.rgb * lit, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    o.id = obj.ids.x;
    o.depth_bits = bitcast<u32>(i.p_cam.z);
    o.nocs = vec4<f32>(clamp(i.nocs, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    return o;
}

@fragment
fn fs_id(i: VOut) -> @location(0) u32 {
    return obj.ids.x;
}
