//! A settled scene through the renderer: every camera view of the scene (objects with their meshes,
//! materials and textures; fixtures as boxes), optionally with a depth-sensor model.

use posebench_core::Finish;
use posebench_core::{Pose, Scene, TriMesh};
use posebench_render::camera::RgbCamera;
use posebench_render::material::{Pattern, Surface};
use posebench_render::sensor::{DepthModel, SensorView, kinect, learned_stereo, stereo};
use posebench_render::texture::{RgbaImage, decode_any, load_texture};
use posebench_render::views::{CameraView, views_for_at};
use posebench_render::{RenderError, RenderItem, RenderParams, RenderedView, Renderer};
use posebench_scenes::Catalog;
use posebench_scenes::assets::gltf_base_color_image;
use posebench_scenes::shapes::cuboid;
use std::collections::BTreeMap;

/// Loads a material's texture: a PNG/JPEG file, or the image embedded in a glTF/GLB file.
fn load_model_texture(path: &std::path::Path) -> Result<RgbaImage, String> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext == "glb" || ext == "gltf" {
        let bytes = gltf_base_color_image(path).map_err(|e| e.to_string())?;
        decode_any(&bytes, path).map_err(|e| e.to_string())
    } else {
        load_texture(path).map_err(|e| e.to_string())
    }
}

/// The cache-key prefix of fixture boxes.
const FIXTURE_MESHES: &str = "box/";

/// One rendered camera of a scene.
pub struct SceneView {
    /// The camera.
    pub camera: CameraView,
    /// What the renderer produced (perfect depth).
    pub view: RenderedView,
    /// Depth after the sensor model (`None` for perfect depth).
    pub sensor_depth_m: Option<Vec<f32>>,
}

/// Meshes and textures for a scene, resolved once.
pub struct SceneAssets {
    meshes: BTreeMap<String, TriMesh>,
    textures: BTreeMap<String, RgbaImage>,
    /// Fixtures as boxes: mesh, its cache key (`box/` and its half-sides: forgotten by the renderer
    /// at each new scene), pose, colour, surface.
    fixtures: Vec<(TriMesh, String, Pose, [f32; 4], Surface)>,
}

impl SceneAssets {
    /// Rebuilds every object's mesh from the catalog and decodes textures (a texture that fails to
    /// decode falls back to the base colour, with a warning).
    pub fn resolve(scene: &Scene, catalog: &Catalog) -> Result<Self, String> {
        let mut meshes = BTreeMap::new();
        let mut textures = BTreeMap::new();
        for o in &scene.objects {
            if meshes.contains_key(&o.model_id) {
                continue;
            }
            let model =
                catalog.model_by_id(&o.model_id).map_err(|e| format!("scene {}: {e}", scene.scene_id))?;
            if let Some(path) = &model.material.base_color_texture
                && let std::collections::btree_map::Entry::Vacant(slot) =
                    textures.entry(path.display().to_string())
            {
                match load_model_texture(path) {
                    Ok(t) => {
                        slot.insert(t);
                    }
                    Err(e) => tracing::warn!("{e}: using the base colour"),
                }
            }
            meshes.insert(o.model_id.clone(), model.mesh);
        }
        let fixtures = scene
            .fixtures
            .iter()
            .map(|f| {
                let h = f.size_m / 2.0;
                let c = f.color_rgba;
                let finish = if f.name.starts_with("conveyor/rail") { Finish::Metal } else { Finish::Matte };
                let seed = scene.seed ^ fnv(&f.name) ^ fnv(&scene.scene_id);
                let half = [h.x as f32, h.y as f32, h.z as f32];
                (
                    cuboid(half, [0.0; 3]).mesh,
                    format!(
                        "{FIXTURE_MESHES}{:08x}{:08x}{:08x}",
                        half[0].to_bits(),
                        half[1].to_bits(),
                        half[2].to_bits()
                    ),
                    f.world_from_fixture,
                    c,
                    Surface::seeded(fixture_pattern(&f.name), finish, seed, [c[0], c[1], c[2]]),
                )
            })
            .collect();
        Ok(SceneAssets { meshes, textures, fixtures })
    }

    fn items<'a>(&'a self, scene: &'a Scene) -> Vec<RenderItem<'a>> {
        let mut items: Vec<RenderItem<'a>> = self
            .fixtures
            .iter()
            .map(|(mesh, key, pose, color, surface)| RenderItem {
                mesh_key: Some(key.as_str()),
                mesh,
                world_from_object: *pose,
                color_rgba: *color,
                texture: None,
                instance_id: 0,
                size_m: [0.0; 3],
                surface: *surface,
            })
            .collect();
        for o in &scene.objects {
            let texture = o.material.base_color_texture.as_ref().and_then(|p| {
                let key = p.display().to_string();
                self.textures.get_key_value(&key).map(|(k, t)| (k.as_str(), t))
            });
            items.push(RenderItem {
                mesh_key: Some(o.model_id.as_str()),
                mesh: &self.meshes[&o.model_id],
                world_from_object: o.world_from_object,
                color_rgba: o.material.base_color_rgba,
                texture,
                instance_id: o.instance_id,
                size_m: [o.size_m.x as f32, o.size_m.y as f32, o.size_m.z as f32],
                surface: object_surface(scene, o, texture.is_some()),
            });
        }
        items
    }
}

/// The printed or natural pattern of a category's objects (`posebench_render::material`): labels
/// on round packaging, print on boxes and cartons, cardboard on parcels, wood, brushed metal, glazed
/// ceramic, moulded plastic, and mottled organic surfaces; everything else plain plastic.
pub fn pattern_of(category: &str) -> Pattern {
    match category {
        "can" | "soda_can" | "food_can" | "tuna_can" | "chips_tube" | "bottle" | "jar" | "ketchup_bottle"
        | "condiment_bottle" | "cleaning_bottle" | "spray_bottle" | "spray_can" | "detergent_jug"
        | "medicine_bottle" | "yoghurt_cup" | "salt_shaker" | "candle" | "toilet_roll" | "parcel_tube"
        | "tape_roll" | "drum" | "gas_cylinder" | "jerrycan" | "soap_dispenser" | "tube" | "marker"
        | "pen" => Pattern::Label,
        "cereal_box" | "milk_carton" | "tea_box" | "tissue_box" | "egg_carton" | "shoe_box"
        | "product_box" | "book" | "takeaway_box" | "snack_bag" | "folder" | "textured_box" | "toy_block"
        | "domino" | "shape_sorter" | "remote" | "phone" => Pattern::Print,
        "shipping_box" | "cardboard_box" | "padded_envelope" => Pattern::Cardboard,
        "cutting_board" | "pallet" | "crate" | "rolling_pin" | "stool" | "cutlery_tray" => Pattern::Wood,
        "cooking_pot" | "frying_pan" | "saucepan" | "baking_tin" | "fork" | "knife" | "spoon" | "ladle"
        | "whisk" | "wrench" | "pliers" | "hammer" | "screwdriver" | "scissors" | "box_cutter" | "saw"
        | "key" | "funnel" | "bucket" => Pattern::Metal,
        "mug" | "cup" | "plate" | "bowl" | "teapot" | "vase" | "tea_set" | "flower_pot"
        | "mortar_and_pestle" => Pattern::Ceramic,
        "apple" | "orange" | "lemon" | "potato" | "banana" | "fruit" | "bell_pepper" | "mushroom"
        | "bread_loaf" | "bread_slice" | "pizza" | "teddy_bear" | "sponge" | "shoe" | "shopping_bag"
        | "scrub_brush" => Pattern::Organic,
        _ => Pattern::Plastic,
    }
}

/// The pattern of a fixture, by its name: tiled floor, wooden tables, drawers, crates and pallets,
/// laminate shelves, cabinets, totes and bins; the conveyor belt plain.
pub fn fixture_pattern(name: &str) -> Pattern {
    let part = name.split('/').next().unwrap_or(name);
    match part {
        "floor" => Pattern::Tiles,
        "table" | "pallet" | "crate" | "stand" => Pattern::Wood,
        "conveyor" => Pattern::Plain,
        _ if name.starts_with("cabinet/drawer") || name == "cabinet/door" => Pattern::Wood,
        _ => Pattern::Laminate,
    }
}

/// The surface of an object instance: its category's pattern, unless it has its own texture, with
/// colours seeded by the scene seed and instance id (two cans of one scene differ).
fn object_surface(scene: &Scene, o: &posebench_core::ObjectInstance, textured: bool) -> Surface {
    let pattern = if textured { Pattern::Plain } else { pattern_of(&o.category) };
    let seed = scene.seed ^ (u64::from(o.instance_id) << 32) ^ fnv(&scene.scene_id);
    let c = o.material.base_color_rgba;
    Surface::seeded(pattern, o.material.finish, seed, [c[0], c[1], c[2]])
}

fn fnv(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// The colour sensor on view `k` of a scene (seeded by the scene and the view).
pub fn apply_rgb_camera(camera: &RgbCamera, scene: &Scene, k: usize, view: &mut RenderedView) {
    let seed = scene.seed ^ fnv(&scene.scene_id) ^ ((k as u64) << 48);
    camera.apply(&mut view.rgb_hxwx3, view.width as usize, view.height as usize, seed);
}

/// The surface finish of every pixel of a view (fixtures and background: matte).
pub fn finish_map(scene: &Scene, instance_hxw: &[u32]) -> Vec<Finish> {
    // By instance id through a table (ids are small: 1..=objects): one lookup per pixel.
    let top = scene.objects.iter().map(|o| o.instance_id as usize).max().unwrap_or(0);
    let mut by_id = vec![Finish::default(); top + 1];
    for o in &scene.objects {
        by_id[o.instance_id as usize] = o.material.finish;
    }
    instance_hxw.iter().map(|&id| by_id.get(id as usize).copied().unwrap_or_default()).collect()
}

/// Readies the renderer for a new scene. A scene's views share one shadow map, made afresh for
/// every scene rendered. The mesh cache keeps this scene's meshes and the real assets' (a bounded
/// set) and forgets the rest: procedural objects (`category#variant`, nearly every one drawn anew)
/// and fixture boxes of earlier scenes, so that a long run's memory stays flat.
fn start_scene(renderer: &mut Renderer, items: &[RenderItem<'_>]) {
    renderer.forget_shadow_map();
    let used: std::collections::BTreeSet<&str> = items.iter().filter_map(|i| i.mesh_key).collect();
    renderer
        .retain_meshes(|key| used.contains(key) || !(key.starts_with(FIXTURE_MESHES) || key.contains('#')));
}

/// Renders every camera of a scene, with the depth model's output.
pub fn render_scene(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    params: &RenderParams,
    depth_model: &DepthModel,
) -> Result<Vec<SceneView>, RenderError> {
    let items = assets.items(scene);
    start_scene(renderer, &items);
    let mut out = Vec::new();
    for (k, camera) in views_for_at(scene, params.resolution.intrinsics()).into_iter().enumerate() {
        out.push(render_camera(renderer, scene, assets, &items, (camera, k), params, depth_model)?);
    }
    Ok(out)
}

/// Renders the given cameras of a scene (not the scene's own choice of views).
pub fn render_cameras(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    params: &RenderParams,
    depth_model: &DepthModel,
    cameras: Vec<CameraView>,
) -> Result<Vec<SceneView>, RenderError> {
    let items = assets.items(scene);
    start_scene(renderer, &items);
    let mut out = Vec::new();
    for (k, camera) in cameras.into_iter().enumerate() {
        out.push(render_camera(renderer, scene, assets, &items, (camera, k), params, depth_model)?);
    }
    Ok(out)
}

/// Renders one camera of a scene (the `k`-th view or frame: its colour-sensor and depth-sensor
/// noise are seeded by `k`) from the scene's render items.
fn render_camera(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    items: &[RenderItem<'_>],
    (camera, k): (CameraView, usize),
    params: &RenderParams,
    depth_model: &DepthModel,
) -> Result<SceneView, RenderError> {
    let mut view =
        renderer.render(items, &camera.intrinsics, &camera.world_from_camera, &scene.lights, params)?;
    if let Some(rgb_camera) = &params.rgb_camera {
        apply_rgb_camera(rgb_camera, scene, k, &mut view);
    }
    let sensor_depth_m = sensor_depth(renderer, scene, assets, (&camera, k), &view, params, depth_model)?;
    Ok(SceneView { camera, view, sensor_depth_m })
}

/// The frame name of frame `k` of a sequence seen by camera `camera`: `table@007`.
pub fn frame_name(camera: &str, k: u32) -> String {
    format!("{camera}@{k:03}")
}

/// Renders a sequence suite's scene: its main camera (the first of `views_for_at`) moved along
/// `run::sequence::camera_path`, one view per frame, named by [`frame_name`]. The render items,
/// the uploaded meshes and textures and the shadow map are made once and reused by every frame;
/// the colour and depth sensors' noise is redrawn per frame. No frame when the scene has no camera.
pub fn render_sequence(
    renderer: &mut Renderer,
    scene: &Scene,
    (assets, scene_index): (&SceneAssets, u64),
    params: &RenderParams,
    depth_model: &DepthModel,
    sequence: &crate::plan::sequence::SequenceConfig,
) -> Result<Vec<SceneView>, RenderError> {
    let items = assets.items(scene);
    start_scene(renderer, &items);
    let Some(main) = views_for_at(scene, params.resolution.intrinsics()).into_iter().next() else {
        return Ok(Vec::new());
    };
    let pivot = crate::run::sequence::look_at_point(scene, &main.intrinsics, &main.world_from_camera);
    let path = crate::run::sequence::camera_path(
        sequence,
        &main.world_from_camera,
        &pivot,
        scene.seed ^ (scene_index << 20),
    );
    let mut out = Vec::with_capacity(path.len());
    for (k, world_from_camera) in path.into_iter().enumerate() {
        let camera = CameraView {
            name: frame_name(&main.name, k as u32),
            intrinsics: main.intrinsics,
            world_from_camera,
        };
        out.push(render_camera(renderer, scene, assets, &items, (camera, k), params, depth_model)?);
    }
    Ok(out)
}

/// A rendered view as the sensor models read it.
fn sensor_view<'a>(camera: &'a CameraView, view: &'a RenderedView, finish: &'a [Finish]) -> SensorView<'a> {
    SensorView {
        k: &camera.intrinsics,
        depth_hxw_m: &view.depth_hxw_m,
        rgb_hxwx3: &view.rgb_hxwx3,
        finish_hxw: finish,
    }
}

/// The right camera of a stereo pair, rendered (`None` for every other depth model).
fn right_view(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    camera: &CameraView,
    params: &RenderParams,
    depth_model: &DepthModel,
) -> Result<Option<RenderedView>, RenderError> {
    let DepthModel::Stereo(p) = depth_model else { return Ok(None) };
    let left_from_right =
        Pose::new(nalgebra::Rotation3::identity(), nalgebra::Vector3::new(p.baseline_m, 0.0, 0.0));
    let world_from_right = camera.world_from_camera.compose(&left_from_right);
    let params = RenderParams { amodal: false, ..params.clone() };
    let items = assets.items(scene);
    renderer.render(&items, &camera.intrinsics, &world_from_right, &scene.lights, &params).map(Some)
}

/// What a depth model makes of camera `index` of a scene from its render (and, for stereo, the
/// right camera's): `None` for perfect depth.
fn depth_reading(
    scene: &Scene,
    (camera, index): (&CameraView, usize),
    view: &RenderedView,
    right: Option<&RenderedView>,
    depth_model: &DepthModel,
) -> Option<Vec<f32>> {
    if matches!(depth_model, DepthModel::Perfect) {
        return None;
    }
    let seed = scene.seed ^ ((index as u64) << 32);
    let finish = finish_map(scene, &view.instance_hxw);
    let left = sensor_view(camera, view, &finish);
    match (depth_model, right) {
        (DepthModel::Perfect, _) => None,
        (DepthModel::Kinect(p), _) => Some(kinect(&left, p, seed)),
        (DepthModel::LearnedStereo(p), _) => Some(learned_stereo(&left, &view.instance_hxw, p, seed)),
        (DepthModel::Stereo(p), Some(right)) => {
            let right_finish = finish_map(scene, &right.instance_hxw);
            Some(stereo(&left, &sensor_view(camera, right, &right_finish), p, seed))
        }
        (DepthModel::Stereo(_), None) => None,
    }
}

/// What a depth model makes of camera `index` of a scene, given its perfect render (`None` for
/// perfect depth). Stereo renders the right camera of the pair too.
pub fn sensor_depth(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    (camera, index): (&CameraView, usize),
    view: &RenderedView,
    params: &RenderParams,
    depth_model: &DepthModel,
) -> Result<Option<Vec<f32>>, RenderError> {
    let right = right_view(renderer, scene, assets, camera, params, depth_model)?;
    Ok(depth_reading(scene, (camera, index), view, right.as_ref(), depth_model))
}
