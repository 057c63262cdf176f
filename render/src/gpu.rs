//! The wgpu renderer: a depth-only prepass, then one pass that shades each pixel once (depth test
//! "equal") into a colour target, an instance id + linear depth target and, on request, NOCS; on
//! request a second pass gives every object's amodal mask at once: each object is drawn alone
//! into its own cell of an atlas, a cell the size of its image rectangle (its mesh box projected),
//! through a clip-space crop that maps that rectangle onto the cell pixel for pixel. Everything is
//! read back to the CPU; the main pass's targets and readback buffers are kept between views.

use crate::material::Surface;
use crate::texture::RgbaImage;
use nalgebra::{Matrix4, Vector3};
use posebench_core::{CameraIntrinsics, Light, Pose, TriMesh};
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

/// Which graphics API to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    /// Vulkan if an adapter exists, else GL.
    Auto,
    /// Vulkan only (lavapipe on a CPU).
    Vulkan,
    /// GL through EGL only (llvmpipe on a CPU).
    Gl,
}

impl BackendChoice {
    /// From `POSEBENCH_RENDER_BACKEND` (`auto`, `vulkan`, `gl`); `Auto` when unset.
    pub fn from_env() -> Result<Self, RenderError> {
        match std::env::var("POSEBENCH_RENDER_BACKEND").ok().as_deref() {
            None | Some("") | Some("auto") => Ok(BackendChoice::Auto),
            Some("vulkan") => Ok(BackendChoice::Vulkan),
            Some("gl") => Ok(BackendChoice::Gl),
            Some(other) => Err(RenderError::BadBackend(other.to_owned())),
        }
    }
}

/// Rendering failures.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter.
    #[error(
        "no usable graphics adapter for {wanted} (found: {found}). On Debian/Ubuntu install Mesa's CPU Vulkan driver with `apt-get install mesa-vulkan-drivers libvulkan1`, or the GL fallback with `apt-get install libegl-mesa0 libgl1-mesa-dri`; choose with POSEBENCH_RENDER_BACKEND=vulkan|gl"
    )]
    NoAdapter {
        /// What was asked for.
        wanted: String,
        /// What exists.
        found: String,
    },
    /// Bad backend name.
    #[error("POSEBENCH_RENDER_BACKEND={0:?}: allowed values are auto, vulkan, gl")]
    BadBackend(String),
    /// Device creation or a GPU operation failed.
    #[error("render device: {0}")]
    Device(String),
}

/// Rendering options. `Default` is the benchmark's.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Near plane, m. Default 0.05.
    pub near_m: f32,
    /// Far plane, m. Default 20.
    pub far_m: f32,
    /// Background colour (linear RGB). Default mid grey.
    pub background_rgb: [f32; 3],
    /// Render per-object amodal masks and visible fractions. Default true.
    pub amodal: bool,
    /// Shadows from the key light (a shadow map; bilinear PCF, one tap per pixel, ordered over
    /// each 2×2 pixel block). Default true.
    pub shadows: bool,
    /// Render the NOCS map (`RenderedView::nocs_hxwx3`; empty otherwise). Default false: a run
    /// does not need it, `posebench scenes --render` does.
    pub nocs: bool,
    /// Side of the square shadow map, px. Default 1024.
    pub shadow_map_px: u32,
    /// The RGB stream's resolution (the cameras' intrinsics). Default 640×480.
    pub resolution: crate::camera::Resolution,
    /// The colour sensor applied to every view's RGB by the scene renderer (`None`: the perfect
    /// render). Default on.
    pub rgb_camera: Option<crate::camera::RgbCamera>,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            near_m: 0.05,
            far_m: 20.0,
            background_rgb: [0.45, 0.47, 0.5],
            amodal: true,
            shadows: true,
            nocs: false,
            shadow_map_px: 1024,
            resolution: Default::default(),
            rgb_camera: Some(Default::default()),
        }
    }
}

/// One thing to draw.
pub struct RenderItem<'a> {
    /// A key under which the uploaded mesh is cached (the model id); `None` uploads every time.
    pub mesh_key: Option<&'a str>,
    /// The mesh, object frame.
    pub mesh: &'a TriMesh,
    /// Pose.
    pub world_from_object: Pose,
    /// Base colour (linear RGBA).
    pub color_rgba: [f32; 4],
    /// Base-colour texture and its cache key.
    pub texture: Option<(&'a str, &'a RgbaImage)>,
    /// Instance id (0: background, not in masks).
    pub instance_id: u32,
    /// Full box sides (object frame) for NOCS; zero for none.
    pub size_m: [f32; 3],
    /// Pattern, finish and colours of the surface.
    pub surface: Surface,
}

/// An amodal (unoccluded) mask of one instance, kept as the image rectangle that holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct AmodalMask {
    /// Pixels covered if nothing occluded the object.
    pub pixels: usize,
    /// The rectangle of the image the mask lies in: x, y (top left), width, height, px.
    pub rect_px: [u32; 4],
    /// Row-major bitmap of the rectangle (width × height).
    pub mask: Vec<bool>,
}

impl AmodalMask {
    /// The mask over the whole `width` × `height` image, row-major.
    pub fn full_hxw(&self, width: u32, height: u32) -> Vec<bool> {
        let mut out = vec![false; (width * height) as usize];
        let [x0, y0, w, _] = self.rect_px;
        for (r, row) in self.mask.chunks(w.max(1) as usize).enumerate() {
            let at = (y0 as usize + r) * width as usize + x0 as usize;
            out[at..at + row.len()].copy_from_slice(row);
        }
        out
    }
}

/// What one camera sees.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedView {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Row-major RGB8.
    pub rgb_hxwx3: Vec<u8>,
    /// Metric z-depth, m; 0 where nothing was hit.
    pub depth_hxw_m: Vec<f32>,
    /// Visible instance id per pixel (0: background or fixture).
    pub instance_hxw: Vec<u32>,
    /// NOCS map, RGB8 (object coordinates / size + ½), 0 outside objects.
    pub nocs_hxwx3: Vec<u8>,
    /// Amodal masks by instance id (when requested).
    pub amodal: BTreeMap<u32, AmodalMask>,
    /// Visible fraction by instance id (BOP `visib_fract`): visible / amodal pixels.
    pub visib_fract: BTreeMap<u32, f64>,
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    /// The vertices' box in the object frame (min, max), for the image rectangle of amodal masks.
    aabb: [[f32; 3]; 2],
}

/// A headless renderer bound to one adapter.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    /// Main pipelines by [`MainKey`], built on first use.
    pipelines: BTreeMap<MainKey, wgpu::RenderPipeline>,
    shader: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    id_pipeline: wgpu::RenderPipeline,
    /// The main pass's depth prepass.
    depth_pipeline: wgpu::RenderPipeline,
    shadow_pipeline: wgpu::RenderPipeline,
    camera_layout: wgpu::BindGroupLayout,
    shadow_camera_layout: wgpu::BindGroupLayout,
    shadow_sampler: wgpu::Sampler,
    /// A 1×1 shadow map of "lit everywhere", bound when shadows are off.
    no_shadow: wgpu::TextureView,
    object_layout: wgpu::BindGroupLayout,
    texture_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    white: wgpu::BindGroup,
    meshes: BTreeMap<String, GpuMesh>,
    textures: BTreeMap<String, wgpu::BindGroup>,
    /// The last shadow map and the key of the world and light it was drawn for.
    shadow_cache: Option<(u64, wgpu::Texture)>,
    /// The main pass's targets of the last view size.
    frame: Option<FrameTargets>,
}

/// The main pass's targets (colour, id + depth bits, NOCS, z-buffer) and their readback buffers,
/// kept from one render to the next of the same size: allocating them per view cost more than
/// drawing a small scene.
struct FrameTargets {
    size: (u32, u32),
    color: wgpu::Texture,
    id_depth: wgpu::Texture,
    nocs: wgpu::Texture,
    /// Views of colour, id + depth, NOCS and the z-buffer.
    views: Vec<wgpu::TextureView>,
    /// Readback buffers of colour, id + depth and NOCS.
    readback: [wgpu::Buffer; 3],
}

/// FNV-1a, for cache keys.
#[derive(Default)]
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        if self.0 == 0 {
            self.0 = 0xcbf2_9ce4_8422_2325;
        }
        for x in b {
            self.0 = (self.0 ^ u64::from(*x)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
/// The main pass's instance id (x) and linear depth as f32 bits (y), one target and one readback.
const ID_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const OBJECT_STRIDE: u64 = 256;
/// Position, normal, UV.
const VERTEX_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 32,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2],
};
/// No crop: the main pass draws the whole image.
const IDENTITY_CROP: [f32; 4] = [1.0, 1.0, 0.0, 0.0];

fn vertex_bytes(mesh: &TriMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(mesh.positions_m.len() * 32);
    for (i, p) in mesh.positions_m.iter().enumerate() {
        let n = mesh.normals.get(i).copied().unwrap_or([0.0, 1.0, 0.0]);
        let uv = mesh.uvs.get(i).copied().unwrap_or([0.0, 0.0]);
        for x in p.iter().chain(n.iter()).chain(uv.iter()) {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn u32_bytes(values: &[u32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Column-major 4×4 as 16 floats.
fn mat_f32(m: &Matrix4<f64>) -> [f32; 16] {
    let mut out = [0.0f32; 16];
    for (k, v) in m.iter().enumerate() {
        out[k] = *v as f32;
    }
    out
}

/// The OpenCV pinhole projection as a wgpu clip matrix (z in [0, 1], y up in NDC).
pub fn projection(k: &CameraIntrinsics, near: f32, far: f32) -> Matrix4<f64> {
    let (w, h) = (f64::from(k.width_px), f64::from(k.height_px));
    let (n, f) = (f64::from(near), f64::from(far));
    // u = fx·x/z + cx with pixel centres at integers; framebuffer centre of pixel u is u + ½.
    Matrix4::new(
        2.0 * k.fx_px / w,
        0.0,
        2.0 * (k.cx_px + 0.5) / w - 1.0,
        0.0,
        0.0,
        -2.0 * k.fy_px / h,
        1.0 - 2.0 * (k.cy_px + 0.5) / h,
        0.0,
        0.0,
        0.0,
        f / (f - n),
        -f * n / (f - n),
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

/// What selects a main pipeline: the pattern (`Pattern as u32`), whether the item samples a base
/// texture, whether the pass writes NOCS. The first two are the shader's override constants, so
/// that each compiled shader holds only its own surface's code: llvmpipe runs both sides of a
/// branch even when its condition is uniform, so a per-draw `if` would make every pixel pay for
/// the texture sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct MainKey {
    pattern: u32,
    textured: bool,
    nocs: bool,
}

impl MainKey {
    fn of(item: &RenderItem<'_>, params: &RenderParams) -> MainKey {
        MainKey { pattern: item.surface.pattern as u32, textured: item.texture.is_some(), nocs: params.nocs }
    }
}

/// A colour target written whole, without blending.
fn target(format: wgpu::TextureFormat) -> Option<wgpu::ColorTargetState> {
    Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL })
}

/// A pipeline that draws surfaces from the camera (vertex `vs`, both faces, depth test `Less`)
/// into `targets` with fragment entry `entry` and the shader's override `constants`: the main
/// pipelines (one per pattern) and the amodal atlas's.
/// The fragment stage of a surface pipeline: entry point, colour targets, override constants.
struct FragmentStage<'a> {
    entry: &'a str,
    targets: &'a [Option<wgpu::ColorTargetState>],
    constants: &'a [(&'a str, f64)],
}

/// A pipeline through the surface vertex shader `vs`; `fragment: None` for depth only; `depth`:
/// the depth test and whether it writes.
fn surface_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
    label: &str,
    fragment: Option<FragmentStage<'_>>,
    depth: (wgpu::CompareFunction, bool),
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(VERTEX_LAYOUT)],
        },
        primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth.1),
            depth_compare: Some(depth.0),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        }),
        multisample: wgpu::MultisampleState::default(),
        fragment: fragment.map(|f| wgpu::FragmentState {
            module: shader,
            entry_point: Some(f.entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: f.constants,
                ..Default::default()
            },
            targets: f.targets,
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The key light's shadow frame: an orthographic light-clip-from-world matrix along `dir` (the
/// direction the light travels) covering every item's bounding sphere sideways (except items
/// larger than 3 m across, the floor, which only receive) and in depth, and the depth bias
/// (one shadow-map texel of the covered width, in clip depth).
fn shadow_frame(
    items: &[RenderItem<'_>],
    meshes: &[Option<&GpuMesh>],
    dir: &Vector3<f64>,
    map_px: u32,
) -> (Matrix4<f64>, f32) {
    let d = dir.normalize();
    let up = if d.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
    let right = d.cross(&up).normalize();
    let upv = right.cross(&d);
    let spheres: Vec<(Vector3<f64>, f64)> = items
        .iter()
        .zip(meshes)
        .filter_map(|(item, mesh)| {
            let [lo, hi] = (*mesh)?.aabb;
            let lo = Vector3::new(f64::from(lo[0]), f64::from(lo[1]), f64::from(lo[2]));
            let hi = Vector3::new(f64::from(hi[0]), f64::from(hi[1]), f64::from(hi[2]));
            let c = item.world_from_object.transform_point(&nalgebra::Point3::from((lo + hi) / 2.0));
            Some((c.coords, (hi - lo).norm() / 2.0))
        })
        .collect();
    let sideways: Vec<&(Vector3<f64>, f64)> = {
        let small: Vec<_> = spheres.iter().filter(|(_, r)| *r < 1.5).collect();
        if small.is_empty() { spheres.iter().collect() } else { small }
    };
    let range = |axis: &Vector3<f64>, set: &[&(Vector3<f64>, f64)]| {
        set.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (c, r)| {
            (lo.min(axis.dot(c) - r), hi.max(axis.dot(c) + r))
        })
    };
    let all: Vec<&(Vector3<f64>, f64)> = spheres.iter().collect();
    let (x0, x1) = range(&right, &sideways);
    let (y0, y1) = range(&upv, &sideways);
    let (z0, z1) = range(&d, &all);
    let (hx, hy) = (((x1 - x0) / 2.0).max(0.05), ((y1 - y0) / 2.0).max(0.05));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (z0, zr) = (z0 - 0.01, (z1 - z0 + 0.02).max(0.05));
    let m = Matrix4::new(
        right.x / hx,
        right.y / hx,
        right.z / hx,
        -cx / hx,
        upv.x / hy,
        upv.y / hy,
        upv.z / hy,
        -cy / hy,
        d.x / zr,
        d.y / zr,
        d.z / zr,
        -z0 / zr,
        0.0,
        0.0,
        0.0,
        1.0,
    );
    let texel_m = 2.0 * hx.max(hy) / f64::from(map_px);
    (m, (texel_m / zr) as f32)
}

fn pose_matrix(p: &Pose) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(p.rotation.matrix());
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&p.translation_m);
    m
}

/// A depth attachment cleared to the far plane.
fn clear_depth(view: &wgpu::TextureView) -> wgpu::RenderPassDepthStencilAttachment<'_> {
    wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
        stencil_ops: None,
    }
}

fn texture_bind_group(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    layout: &wgpu::BindGroupLayout,
    sampler: &wgpu::Sampler,
    image: &RgbaImage,
) -> wgpu::BindGroup {
    let size = wgpu::Extent3d { width: image.width, height: image.height, depth_or_array_layers: 1 };
    let texture = device.create_texture_with_data(
        queue,
        &wgpu::TextureDescriptor {
            label: Some("base colour"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        &image.pixels,
    );
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("texture"),
        layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&view) },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(sampler) },
        ],
    })
}

impl Renderer {
    /// Opens an adapter and builds the pipelines.
    pub fn new(choice: BackendChoice) -> Result<Self, RenderError> {
        let tries: &[(wgpu::Backends, &str)] = match choice {
            BackendChoice::Auto => &[(wgpu::Backends::VULKAN, "vulkan"), (wgpu::Backends::GL, "gl")],
            BackendChoice::Vulkan => &[(wgpu::Backends::VULKAN, "vulkan")],
            BackendChoice::Gl => &[(wgpu::Backends::GL, "gl")],
        };
        let mut found = Vec::new();
        for (backends, name) in tries {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
            desc.backends = *backends;
            let instance = wgpu::Instance::new(desc);
            let adapters = pollster::block_on(instance.enumerate_adapters(*backends));
            found.extend(
                adapters.iter().map(|a| format!("{} ({:?})", a.get_info().name, a.get_info().backend)),
            );
            let options = wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            };
            let Ok(adapter) = pollster::block_on(instance.request_adapter(&options)) else {
                tracing::debug!("no {name} adapter");
                continue;
            };
            return Self::with_adapter(adapter);
        }
        Err(RenderError::NoAdapter {
            wanted: format!("{choice:?}"),
            found: if found.is_empty() { "nothing".into() } else { found.join(", ") },
        })
    }

    fn with_adapter(adapter: wgpu::Adapter) -> Result<Self, RenderError> {
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("posebench"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("posebench shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let uniform_entry = |dynamic: bool| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[
                uniform_entry(false),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let shadow_camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow camera"),
            entries: &[uniform_entry(false)],
        });
        let object_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("object"),
            entries: &[uniform_entry(true)],
        });
        let texture_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("texture"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("posebench layout"),
            bind_group_layouts: &[Some(&camera_layout), Some(&object_layout), Some(&texture_layout)],
            immediate_size: 0,
        });
        let vertex_layout = Some(VERTEX_LAYOUT);
        let primitive = wgpu::PrimitiveState { cull_mode: None, ..Default::default() };
        let id_stage = FragmentStage { entry: "fs_id", targets: &[target(ID_FORMAT)], constants: &[] };
        let id_pipeline = surface_pipeline(
            &device,
            &layout,
            &shader,
            "amodal",
            Some(id_stage),
            (wgpu::CompareFunction::Less, true),
        );
        // Depth only, through the same vertex shader as the main pass (its position is @invariant),
        // so that the main pass shades each pixel once: where its depth equals the nearest.
        let depth_pipeline = surface_pipeline(
            &device,
            &layout,
            &shader,
            "depth prepass",
            None,
            (wgpu::CompareFunction::Less, true),
        );
        let shadow_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shadow layout"),
            bind_group_layouts: &[Some(&shadow_camera_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let shadow_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow"),
            layout: Some(&shadow_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: std::slice::from_ref(&vertex_layout),
            },
            primitive,
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState { constant: 2, slope_scale: 2.0, clamp: 0.0 },
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let no_shadow = device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("no shadow"),
                size: wgpu::Extent3d { width: 1, height: 1, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH_FORMAT,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
            .create_view(&Default::default());
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let white = texture_bind_group(
            &device,
            &queue,
            &texture_layout,
            &sampler,
            &RgbaImage { width: 1, height: 1, pixels: vec![255; 4] },
        );
        Ok(Renderer {
            device,
            queue,
            info,
            pipelines: BTreeMap::new(),
            shader,
            layout,
            id_pipeline,
            depth_pipeline,
            shadow_pipeline,
            camera_layout,
            shadow_camera_layout,
            shadow_sampler,
            no_shadow,
            object_layout,
            texture_layout,
            sampler,
            white,
            meshes: BTreeMap::new(),
            textures: BTreeMap::new(),
            shadow_cache: None,
            frame: None,
        })
    }

    /// The main pipeline of a key (colour, id + depth bits, and NOCS when asked for), with the
    /// shader's `PATTERN` and `TEXTURED` constants set. It shades where the depth prepass left the
    /// nearest depth.
    fn main_pipeline(&self, key: MainKey) -> wgpu::RenderPipeline {
        let targets = [target(COLOR_FORMAT), target(ID_DEPTH_FORMAT), target(COLOR_FORMAT)];
        let (targets, entry) = if key.nocs { (&targets[..], "fs") } else { (&targets[..2], "fs_no_nocs") };
        let constants =
            [("PATTERN", f64::from(key.pattern)), ("TEXTURED", if key.textured { 1.0 } else { 0.0 })];
        let depth = (wgpu::CompareFunction::Equal, false);
        let stage = FragmentStage { entry, targets, constants: &constants };
        surface_pipeline(&self.device, &self.layout, &self.shader, "main", Some(stage), depth)
    }

    /// Forgets the cached shadow map, so that the next render draws it again (a new scene does
    /// anyway; benchmarks call this to time a scene's first view honestly).
    pub fn forget_shadow_map(&mut self) {
        self.shadow_cache = None;
    }

    /// Keeps the uploaded meshes whose cache key passes `keep` and forgets the rest (per-scene
    /// geometry, so that the cache does not grow over a long run).
    pub fn retain_meshes(&mut self, keep: impl Fn(&str) -> bool) {
        self.meshes.retain(|key, _| keep(key));
    }

    /// How many meshes are uploaded and kept.
    pub fn cached_meshes(&self) -> usize {
        self.meshes.len()
    }

    /// The adapter's name and backend, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)`.
    pub fn adapter_name(&self) -> String {
        format!("{} ({:?})", self.info.name, self.info.backend)
    }

    fn texture_bind_group(&self, image: &RgbaImage) -> wgpu::BindGroup {
        texture_bind_group(&self.device, &self.queue, &self.texture_layout, &self.sampler, image)
    }

    fn upload_mesh(&self, mesh: &TriMesh) -> GpuMesh {
        let vertices = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertices"),
            contents: &vertex_bytes(mesh),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let flat: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        let indices = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: &u32_bytes(&flat),
            usage: wgpu::BufferUsages::INDEX,
        });
        let mut aabb = [[f32::INFINITY; 3], [f32::NEG_INFINITY; 3]];
        for p in &mesh.positions_m {
            for i in 0..3 {
                aabb[0][i] = aabb[0][i].min(p[i]);
                aabb[1][i] = aabb[1][i].max(p[i]);
            }
        }
        GpuMesh { vertices, indices, count: flat.len() as u32, aabb }
    }

    /// The main pass's targets and readback buffers for a `w` × `h` view.
    fn frame_targets(&self, w: u32, h: u32) -> FrameTargets {
        let color = self.target(w, h, COLOR_FORMAT);
        let id_depth = self.target(w, h, ID_DEPTH_FORMAT);
        let nocs = self.target(w, h, COLOR_FORMAT);
        let zbuf = self.target(w, h, DEPTH_FORMAT);
        let views =
            [&color, &id_depth, &nocs, &zbuf].iter().map(|t| t.create_view(&Default::default())).collect();
        let readback =
            [self.readback_buffer(w, h, 4), self.readback_buffer(w, h, 8), self.readback_buffer(w, h, 4)];
        FrameTargets { size: (w, h), color, id_depth, nocs, views, readback }
    }

    fn target(&self, w: u32, h: u32, format: wgpu::TextureFormat) -> wgpu::Texture {
        self.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        })
    }

    /// Renders the items from a camera. Lights are in the world frame.
    pub fn render(
        &mut self,
        items: &[RenderItem<'_>],
        intrinsics: &CameraIntrinsics,
        world_from_camera: &Pose,
        lights: &[Light],
        params: &RenderParams,
    ) -> Result<RenderedView, RenderError> {
        let (w, h) = (intrinsics.width_px, intrinsics.height_px);
        let camera_from_world = world_from_camera.inverse();
        // Uploads (cached by key).
        let mut transient: Vec<GpuMesh> = Vec::new();
        for item in items {
            match item.mesh_key {
                Some(key) if !self.meshes.contains_key(key) => {
                    let m = self.upload_mesh(item.mesh);
                    self.meshes.insert(key.to_owned(), m);
                }
                Some(_) => {}
                None => transient.push(self.upload_mesh(item.mesh)),
            }
            if let Some((key, image)) = item.texture.filter(|(key, _)| !self.textures.contains_key(*key)) {
                let bg = self.texture_bind_group(image);
                self.textures.insert(key.to_owned(), bg);
            }
        }
        for item in items {
            let key = MainKey::of(item, params);
            if !self.pipelines.contains_key(&key) {
                let p = self.main_pipeline(key);
                self.pipelines.insert(key, p);
            }
        }
        // Camera uniform: projection and lights in the camera frame.
        let light = |role: &str| lights.iter().find(|l| l.role == role);
        let dir = |l: Option<&Light>| {
            let d =
                l.map_or(Vector3::new(0.0, 0.0, -1.0), |l| camera_from_world.rotation * l.direction_world);
            [d.x as f32, d.y as f32, d.z as f32, 0.0]
        };
        let rgb = |l: Option<&Light>, default: f32| {
            let c = l.map_or([default; 3], |l| l.intensity_rgb);
            [c[0], c[1], c[2], 0.0]
        };
        // Each item's mesh: cached by key, or uploaded for this call (in item order).
        let mut uploaded = transient.iter();
        let meshes: Vec<Option<&GpuMesh>> = items
            .iter()
            .map(|item| match item.mesh_key {
                Some(key) => self.meshes.get(key),
                None => uploaded.next(),
            })
            .collect();
        let key = light("key").filter(|l| l.direction_world.norm() > 1e-9);
        let shadow = match key {
            Some(l) if params.shadows && params.shadow_map_px > 0 => {
                Some(shadow_frame(items, &meshes, &l.direction_world, params.shadow_map_px))
            }
            _ => None,
        };
        let light_from_camera =
            shadow.as_ref().map_or(Matrix4::identity(), |(m, _)| m * pose_matrix(world_from_camera));
        let mut cam = Vec::with_capacity(56);
        cam.extend_from_slice(&mat_f32(&projection(intrinsics, params.near_m, params.far_m)));
        cam.extend_from_slice(&dir(light("key")));
        cam.extend_from_slice(&rgb(light("key"), 0.8));
        cam.extend_from_slice(&dir(light("fill")));
        cam.extend_from_slice(&rgb(light("fill"), 0.3));
        cam.extend_from_slice(&rgb(light("ambient"), 0.2));
        cam.extend_from_slice(&mat_f32(&light_from_camera));
        let map_px = params.shadow_map_px.max(1);
        cam.extend_from_slice(&[
            1.0 / map_px as f32,
            if shadow.is_some() { 1.0 } else { 0.0 },
            shadow.as_ref().map_or(0.0, |(_, bias)| *bias),
            0.0,
        ]);
        let cam_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("camera"),
            contents: &f32_bytes(&cam),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        // The shadow map depends on the world and the light only: the views of one scene share it.
        let shadow_key = key.map(|l| {
            let mut h = Fnv::default();
            l.direction_world.iter().for_each(|v| h.f64(*v));
            h.u64(u64::from(map_px));
            for (k, item) in items.iter().enumerate() {
                match item.mesh_key {
                    Some(m) => h.bytes(m.as_bytes()),
                    None => {
                        h.u64(k as u64 | 1 << 63);
                        item.mesh.positions_m.iter().flatten().for_each(|v| h.u64(u64::from(v.to_bits())));
                    }
                }
                item.world_from_object.rotation.matrix().iter().for_each(|v| h.f64(*v));
                item.world_from_object.translation_m.iter().for_each(|v| h.f64(*v));
            }
            h.0
        });
        let mut draw_shadow = false;
        if let (Some(_), Some(k)) = (&shadow, shadow_key)
            && self.shadow_cache.as_ref().is_none_or(|(cached, _)| *cached != k)
        {
            let texture = self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("shadow map"),
                size: wgpu::Extent3d { width: map_px, height: map_px, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            });
            self.shadow_cache = Some((k, texture));
            draw_shadow = true;
        }
        let shadow_view =
            shadow.as_ref().and(self.shadow_cache.as_ref()).map(|(_, t)| t.create_view(&Default::default()));
        let cam_bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &self.camera_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: cam_buf.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(
                        shadow_view.as_ref().unwrap_or(&self.no_shadow),
                    ),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.shadow_sampler),
                },
            ],
        });
        // Object uniforms, one 256-byte slot each.
        let camera_from_object: Vec<Pose> =
            items.iter().map(|item| camera_from_world.compose(&item.world_from_object)).collect();
        let obj_bg = self.object_uniforms(items, &camera_from_object, &vec![IDENTITY_CROP; items.len()]);

        let frame = match self.frame.take() {
            Some(f) if f.size == (w, h) => f,
            _ => self.frame_targets(w, h),
        };
        let views = &frame.views;
        let bg = params.background_rgb;
        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render") });
        if let Some(view) = shadow_view.as_ref().filter(|_| draw_shadow) {
            let shadow_cam = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("shadow camera"),
                layout: &self.shadow_camera_layout,
                entries: &[wgpu::BindGroupEntry { binding: 0, resource: cam_buf.as_entire_binding() }],
            });
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("shadow"),
                color_attachments: &[],
                depth_stencil_attachment: Some(clear_depth(view)),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.shadow_pipeline);
            pass.set_bind_group(0, &shadow_cam, &[]);
            for (k, mesh) in meshes.iter().enumerate() {
                let Some(mesh) = mesh else { continue };
                pass.set_bind_group(1, &obj_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
        }
        // Front to back (large items such as the floor last), so that the depth test rejects
        // hidden fragments early.
        let mut order: Vec<usize> = (0..items.len()).collect();
        let key = |k: usize| {
            let big = meshes[k]
                .is_some_and(|m| (0..3).map(|i| m.aabb[1][i] - m.aabb[0][i]).fold(0.0f32, f32::max) > 3.0);
            camera_from_object[k].translation_m.z + if big { 1e3 } else { 0.0 }
        };
        order.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
        {
            // The depth prepass: the nearest depth of every pixel, so that the main pass shades
            // each pixel once (its depth test is "equal").
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("depth prepass"),
                color_attachments: &[],
                depth_stencil_attachment: Some(clear_depth(&views[3])),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.depth_pipeline);
            pass.set_bind_group(0, &cam_bg, &[]);
            pass.set_bind_group(2, &self.white, &[]);
            for &k in &order {
                let Some(mesh) = meshes[k] else { continue };
                pass.set_bind_group(1, &obj_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
        }
        {
            let clear = |c: wgpu::Color| wgpu::Operations {
                load: wgpu::LoadOp::Clear(c),
                store: wgpu::StoreOp::Store,
            };
            let attach = |view, c| {
                Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: clear(c),
                })
            };
            let background =
                wgpu::Color { r: f64::from(bg[0]), g: f64::from(bg[1]), b: f64::from(bg[2]), a: 1.0 };
            let mut color_attachments =
                vec![attach(&views[0], background), attach(&views[1], wgpu::Color::TRANSPARENT)];
            if params.nocs {
                color_attachments.push(attach(&views[2], wgpu::Color::TRANSPARENT));
            }
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("main"),
                color_attachments: &color_attachments,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &views[3],
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &cam_bg, &[]);
            // Back to front: where two surfaces have the same depth, the one drawn last passes the
            // "equal" test last and stays, so reversing the prepass's order keeps the surface that
            // a front-to-back "less" pass would have kept.
            let mut bound = None;
            for k in order.into_iter().rev() {
                let (item, Some(mesh)) = (&items[k], meshes[k]) else { continue };
                let key = MainKey::of(item, params);
                if bound != Some(key) {
                    pass.set_pipeline(&self.pipelines[&key]);
                    bound = Some(key);
                }
                let tex = item.texture.map_or(&self.white, |(key, _)| &self.textures[key]);
                pass.set_bind_group(1, &obj_bg, &[(k as u64 * OBJECT_STRIDE) as u32]);
                pass.set_bind_group(2, tex, &[]);
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.count, 0, 0..1);
            }
        }
        self.copy_into(&mut encoder, &frame.color, &frame.readback[0], w, h, 4);
        self.copy_into(&mut encoder, &frame.id_depth, &frame.readback[1], w, h, 8);
        if params.nocs {
            self.copy_into(&mut encoder, &frame.nocs, &frame.readback[2], w, h, 4);
        }
        self.queue.submit([encoder.finish()]);
        // Read straight from the mapped rows into the outputs (no intermediate copy).
        let (n, wu) = ((w * h) as usize, w as usize);
        let mut rgb_hxwx3 = vec![0u8; n * 3];
        self.map_rows(&frame.readback[0], w, h, 4, |y, row| {
            let dst = &mut rgb_hxwx3[y * wu * 3..(y + 1) * wu * 3];
            for (d, p) in dst.as_chunks_mut::<3>().0.iter_mut().zip(row.as_chunks::<4>().0) {
                *d = [p[0], p[1], p[2]];
            }
        })?;
        let mut instance_hxw = vec![0u32; n];
        let mut depth_hxw_m = vec![0f32; n];
        self.map_rows(&frame.readback[1], w, h, 8, |y, row| {
            let ids = &mut instance_hxw[y * wu..(y + 1) * wu];
            let depths = &mut depth_hxw_m[y * wu..(y + 1) * wu];
            for ((id, d), b) in ids.iter_mut().zip(depths.iter_mut()).zip(row.as_chunks::<8>().0) {
                *id = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                *d = f32::from_le_bytes([b[4], b[5], b[6], b[7]]);
            }
        })?;
        let nocs_raw = if params.nocs { self.map_bpp(&frame.readback[2], w, h, 4)? } else { Vec::new() };
        self.frame = Some(frame);
        let mut nocs_hxwx3 = Vec::with_capacity(if params.nocs { n * 3 } else { 0 });
        for (p, id) in nocs_raw.chunks_exact(4).zip(&instance_hxw) {
            nocs_hxwx3.extend(if *id != 0 { [p[0], p[1], p[2]] } else { [0, 0, 0] });
        }
        let mut view = RenderedView {
            width: w,
            height: h,
            rgb_hxwx3,
            depth_hxw_m,
            instance_hxw,
            nocs_hxwx3,
            amodal: BTreeMap::new(),
            visib_fract: BTreeMap::new(),
        };
        if params.amodal {
            self.amodal(items, &meshes, &camera_from_object, intrinsics, params.near_m, &cam_bg, &mut view)?;
        }
        Ok(view)
    }

    /// The object uniforms, one 256-byte slot per item, each with its clip-space crop.
    fn object_uniforms(
        &self,
        items: &[RenderItem<'_>],
        camera_from_object: &[Pose],
        crops: &[[f32; 4]],
    ) -> wgpu::BindGroup {
        let mut obj_data = vec![0u8; (items.len().max(1) as u64 * OBJECT_STRIDE) as usize];
        for (k, item) in items.iter().enumerate() {
            let m = pose_matrix(&camera_from_object[k]);
            let inv = item.size_m.map(|s| if s > 0.0 { 1.0 / s } else { 0.0 });
            let mut bytes = f32_bytes(&mat_f32(&m));
            bytes.extend(f32_bytes(&item.color_rgba));
            bytes.extend(f32_bytes(&[inv[0], inv[1], inv[2], 0.0]));
            let sf = &item.surface;
            bytes.extend(u32_bytes(&[
                item.instance_id,
                // Unused: whether the item is textured is the pipeline's `TEXTURED` constant.
                0,
                sf.pattern as u32,
                sf.seed,
            ]));
            bytes.extend(f32_bytes(&crops[k]));
            bytes.extend(f32_bytes(&[sf.color2[0], sf.color2[1], sf.color2[2], sf.finish.index() as f32]));
            bytes.extend(f32_bytes(&[sf.color3[0], sf.color3[1], sf.color3[2], 0.0]));
            let at = k * OBJECT_STRIDE as usize;
            obj_data[at..at + bytes.len()].copy_from_slice(&bytes);
        }
        let obj_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("objects"),
            contents: &obj_data,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("objects"),
            layout: &self.object_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &obj_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(OBJECT_STRIDE),
                }),
            }],
        })
    }

    /// Every object's amodal mask in one pass: each object with an instance id is drawn alone into
    /// its cell of an atlas (shelf-packed; several atlases when one would exceed the adapter's
    /// texture size), the cell being the image rectangle of its mesh box (the whole image when the
    /// box reaches behind the near plane), mapped there by a clip-space crop so that its pixels
    /// are the image's pixels shifted by whole numbers. One submission, one readback per atlas.
    #[allow(clippy::too_many_arguments)]
    fn amodal(
        &self,
        items: &[RenderItem<'_>],
        meshes: &[Option<&GpuMesh>],
        camera_from_object: &[Pose],
        k: &CameraIntrinsics,
        near_m: f32,
        cam_bg: &wgpu::BindGroup,
        view: &mut RenderedView,
    ) -> Result<(), RenderError> {
        let (w, h) = (view.width, view.height);
        let mut visible = BTreeMap::<u32, usize>::new();
        for &id in &view.instance_hxw {
            if id != 0 {
                *visible.entry(id).or_default() += 1;
            }
        }
        // Each object's image rectangle [x0, y0, x1, y1) (empty when it is out of the image).
        let rect_of = |mesh: &GpuMesh, pose: &Pose| -> [u32; 4] {
            let [lo, hi] = mesh.aabb;
            let (mut u0, mut v0, mut u1, mut v1) =
                (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for corner in 0..8 {
                let pick = |i: usize| f64::from(if corner >> i & 1 == 0 { lo[i] } else { hi[i] });
                let p = pose.transform_point(&nalgebra::Point3::new(pick(0), pick(1), pick(2)));
                if p.z <= f64::from(near_m) {
                    return [0, 0, w, h];
                }
                let (u, v) = (k.fx_px * p.x / p.z + k.cx_px, k.fy_px * p.y / p.z + k.cy_px);
                (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
            }
            // Pixel centres at integers: a pixel x is covered only if u0 ≤ x + ½ ≤ u1; one to spare.
            let clamp = |x: f64, n: u32| x.clamp(0.0, f64::from(n)) as u32;
            [
                clamp(u0.floor() - 1.0, w),
                clamp(v0.floor() - 1.0, h),
                clamp(u1.ceil() + 2.0, w),
                clamp(v1.ceil() + 2.0, h),
            ]
        };
        let max_side = self.device.limits().max_texture_dimension_2d;
        let atlas_w = w.min(max_side);
        // (item, image rect x0 y0 w h, atlas index, cell x, y)
        let mut cells: Vec<(usize, [u32; 4], usize, u32, u32)> = Vec::new();
        for (i, (item, mesh)) in items.iter().zip(meshes).enumerate() {
            let Some(mesh) = mesh else { continue };
            if item.instance_id == 0 {
                continue;
            }
            let [x0, y0, x1, y1] = rect_of(mesh, &camera_from_object[i]);
            if x1 <= x0 || y1 <= y0 {
                view.visib_fract.insert(item.instance_id, 0.0);
                view.amodal.insert(
                    item.instance_id,
                    AmodalMask { pixels: 0, rect_px: [0, 0, 0, 0], mask: Vec::new() },
                );
                continue;
            }
            cells.push((i, [x0, y0, x1 - x0, y1 - y0], 0, 0, 0));
        }
        // Shelf packing, tallest first.
        let mut order: Vec<usize> = (0..cells.len()).collect();
        order.sort_by_key(|&c| (std::cmp::Reverse(cells[c].1[3]), c));
        let (mut atlas, mut x, mut y, mut shelf) = (0usize, 0u32, 0u32, 0u32);
        let mut heights = vec![0u32];
        for &c in &order {
            let [_, _, cw, ch] = cells[c].1;
            if x + cw > atlas_w {
                (x, y, shelf) = (0, y + shelf, 0);
            }
            if y + ch > max_side {
                (atlas, x, y, shelf) = (atlas + 1, 0, 0, 0);
                heights.push(0);
            }
            cells[c].2 = atlas;
            cells[c].3 = x;
            cells[c].4 = y;
            x += cw;
            shelf = shelf.max(ch);
            heights[atlas] = heights[atlas].max(y + ch);
        }
        if cells.is_empty() {
            return Ok(());
        }
        // The crop that maps the image rectangle onto the cell (derivation in the shader's terms:
        // window x = (ndc + 1)/2 · W in the image, (ndc' + 1)/2 · cw + cell x in the atlas).
        let mut crops = vec![IDENTITY_CROP; items.len()];
        for &(i, [x0, y0, cw, ch], _, _, _) in &cells {
            let (fw, fh, x0, y0, cw, ch) = (w as f32, h as f32, x0 as f32, y0 as f32, cw as f32, ch as f32);
            crops[i] = [fw / cw, fh / ch, (fw - 2.0 * x0) / cw - 1.0, 1.0 - (fh - 2.0 * y0) / ch];
        }
        let obj_bg = self.object_uniforms(items, camera_from_object, &crops);
        let mut encoder = self.device.create_command_encoder(&Default::default());
        let mut readbacks = Vec::new();
        for (a, &ah) in heights.iter().enumerate() {
            let ids = self.target(atlas_w, ah.max(1), ID_FORMAT);
            let zbuf = self.target(atlas_w, ah.max(1), DEPTH_FORMAT);
            let (id_view, z_view) =
                (ids.create_view(&Default::default()), zbuf.create_view(&Default::default()));
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("amodal atlas"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &id_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: Some(clear_depth(&z_view)),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&self.id_pipeline);
                pass.set_bind_group(0, cam_bg, &[]);
                pass.set_bind_group(2, &self.white, &[]);
                for &(i, [_, _, cw, ch], atlas, cx, cy) in &cells {
                    let Some(mesh) = meshes[i].filter(|_| atlas == a) else { continue };
                    pass.set_viewport(cx as f32, cy as f32, cw as f32, ch as f32, 0.0, 1.0);
                    pass.set_scissor_rect(cx, cy, cw, ch);
                    pass.set_bind_group(1, &obj_bg, &[(i as u64 * OBJECT_STRIDE) as u32]);
                    pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                    pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(0..mesh.count, 0, 0..1);
                }
            }
            readbacks.push((self.copy_out(&mut encoder, &ids, atlas_w, ah.max(1)), ah.max(1)));
        }
        self.queue.submit([encoder.finish()]);
        let raws: Vec<Vec<u8>> =
            readbacks.iter().map(|(b, ah)| self.map(b, atlas_w, *ah)).collect::<Result<_, _>>()?;
        for &(i, [x0, y0, cw, ch], atlas, cx, cy) in &cells {
            let raw = &raws[atlas];
            let id = items[i].instance_id;
            let mut mask = Vec::with_capacity((cw * ch) as usize);
            for r in 0..ch {
                let at = (((cy + r) * atlas_w + cx) * 4) as usize;
                mask.extend(raw[at..at + (cw * 4) as usize].chunks(4).map(|b| b.iter().any(|&x| x != 0)));
            }
            let pixels = mask.iter().filter(|&&m| m).count();
            let vis = visible.get(&id).copied().unwrap_or(0);
            view.visib_fract.insert(id, if pixels > 0 { vis as f64 / pixels as f64 } else { 0.0 });
            view.amodal.insert(id, AmodalMask { pixels, rect_px: [x0, y0, cw, ch], mask });
        }
        Ok(())
    }

    fn copy_out(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        w: u32,
        h: u32,
    ) -> wgpu::Buffer {
        let buffer = self.readback_buffer(w, h, 4);
        self.copy_into(encoder, texture, &buffer, w, h, 4);
        buffer
    }

    /// A buffer that holds a `w` × `h` image of `bpp` bytes per pixel with rows padded to 256 bytes.
    fn readback_buffer(&self, w: u32, h: u32, bpp: u32) -> wgpu::Buffer {
        let row = (w * bpp).div_ceil(256) * 256;
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: u64::from(row * h),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        })
    }

    fn copy_into(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        buffer: &wgpu::Buffer,
        w: u32,
        h: u32,
        bpp: u32,
    ) {
        let row = (w * bpp).div_ceil(256) * 256;
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
    }

    /// Maps a readback buffer of 4 bytes per pixel and strips the row padding: W×H×4 bytes.
    fn map(&self, buffer: &wgpu::Buffer, w: u32, h: u32) -> Result<Vec<u8>, RenderError> {
        self.map_bpp(buffer, w, h, 4)
    }

    /// Maps a readback buffer of `bpp` bytes per pixel and strips the row padding: W×H×bpp bytes
    /// (the buffer is unmapped again, ready for reuse). A failed map or poll is an error, never an
    /// empty image.
    fn map_bpp(&self, buffer: &wgpu::Buffer, w: u32, h: u32, bpp: u32) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::with_capacity((w * h * bpp) as usize);
        self.map_rows(buffer, w, h, bpp, |_, row| out.extend_from_slice(row))?;
        Ok(out)
    }

    /// Maps a readback buffer of `bpp` bytes per pixel and hands each of its `h` rows, without the
    /// padding (W×bpp bytes), to `row(y, bytes)`; then unmaps it, ready for reuse. A failed map or
    /// poll is an error, never an empty image.
    fn map_rows(
        &self,
        buffer: &wgpu::Buffer,
        w: u32,
        h: u32,
        bpp: u32,
        mut row_fn: impl FnMut(usize, &[u8]),
    ) -> Result<(), RenderError> {
        let row = ((w * bpp).div_ceil(256) * 256) as usize;
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Device(format!("poll: {e}")))?;
        rx.recv()
            .map_err(|e| RenderError::Device(format!("readback never mapped: {e}")))?
            .map_err(|e| RenderError::Device(format!("readback map: {e}")))?;
        {
            let data =
                slice.get_mapped_range().map_err(|e| RenderError::Device(format!("readback range: {e}")))?;
            for y in 0..h as usize {
                row_fn(y, &data[y * row..y * row + (w * bpp) as usize]);
            }
        }
        buffer.unmap();
        Ok(())
    }
}
