//! The object catalog: 61 procedural categories over the three domains (40 zero-shot, 21 train),
//! plus any real assets loaded from manifests (see [`crate::assets`]). The thin and elongated
//! family (cutlery, tools, pens, phone, cutting board) lives in `tools`, loose produce in `produce`.
//!
//! Every category documents its canonical frame (y up; which way is front), its Omni6DPose symmetry,
//! its material and its split. A model is identified by `category#variant`; the variant number seeds
//! the category's parametric generator, so the same id always rebuilds the same mesh.

use crate::rng::Rng;
use posebench_core::{Domain, Finish, Material, SymLabel, TriMesh};
use rapier3d::prelude::SharedShape;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Where a model came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelSource {
    /// A procedural category and its variant number.
    Procedural {
        /// Variant number (seeds the generator).
        variant: u64,
    },
    /// A real asset file.
    Asset {
        /// Manifest id.
        id: String,
        /// Resolved file path.
        path: String,
    },
}

/// A concrete object model: mesh in the object frame (bbox-centred, y up), collider pieces, material.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// `category#variant` or the asset id.
    pub model_id: String,
    /// Category name.
    pub category: String,
    /// Domain.
    pub domain: Domain,
    /// Split.
    pub split: posebench_core::Split,
    /// Symmetry label.
    pub symmetry: SymLabel,
    /// Render mesh.
    pub mesh: TriMesh,
    /// Convex collider pieces; empty means "use the hull of the mesh" (assets) or a decomposition.
    pub parts: Vec<Vec<[f32; 3]>>,
    /// Whether the collider should be a convex decomposition of the mesh (concave assets).
    pub decompose: bool,
    /// Full bounding-box side lengths, metres.
    pub size_m: [f32; 3],
    /// Material.
    pub material: Material,
    /// Provenance.
    pub source: ModelSource,
}

impl ObjectModel {
    /// The model's collider, computed anew: its convex pieces, a convex decomposition of its mesh
    /// (concave assets), or its mesh's hull. [`Catalog::collider`] caches the assets'.
    pub fn own_collider(&self) -> Option<SharedShape> {
        if !self.parts.is_empty() {
            return crate::physics::shape_from_parts(&self.parts);
        }
        let verts: Vec<rapier3d::math::Vector> =
            self.mesh.positions_m.iter().map(|p| rapier3d::math::Vector::new(p[0], p[1], p[2])).collect();
        if self.decompose {
            return Some(SharedShape::convex_decomposition(&verts, &self.mesh.triangles));
        }
        SharedShape::convex_hull(&verts)
    }
}

macro_rules! rgb {
    ($($r:expr, $g:expr, $b:expr);* $(;)?) => { &[$([$r, $g, $b]),*] };
}

mod category;
mod household;
mod logistics;
pub mod parts;
mod produce;
mod supermarket;
mod tools;

pub use category::Category;

/// The built-in categories.
pub fn builtin_categories() -> Vec<Category> {
    let mut out = supermarket::categories();
    out.extend(household::categories());
    out.extend(logistics::categories());
    out.extend(produce::categories());
    out.extend(tools::categories());
    out
}

/// The catalog: procedural categories plus models from asset manifests.
pub struct Catalog {
    categories: Vec<Category>,
    /// The articulated fixtures' parts ([`parts`]): models of their own, in no suite's pool.
    parts: Vec<Category>,
    assets: Vec<ObjectModel>,
    /// Colliders of asset models, built once (a convex decomposition can take a few hundred ms).
    colliders: Mutex<BTreeMap<String, SharedShape>>,
}

/// No such category or model.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("unknown category {0:?}")]
pub struct UnknownCategory(pub String);

impl Default for Catalog {
    fn default() -> Self {
        Catalog::builtin()
    }
}

impl Catalog {
    /// The built-in procedural catalog.
    pub fn builtin() -> Self {
        Catalog {
            categories: builtin_categories(),
            parts: parts::categories(),
            assets: Vec::new(),
            colliders: Mutex::new(BTreeMap::new()),
        }
    }

    /// Adds real asset models (from [`crate::assets::load_manifest`]). An asset of a procedural
    /// category's name joins that category, and takes its split and domain: a category has one split.
    /// Returns a warning for each asset whose manifest split disagreed.
    pub fn add_assets(&mut self, models: Vec<ObjectModel>) -> Vec<String> {
        let mut warnings = Vec::new();
        for mut m in models {
            if let Some(c) = self.categories.iter().find(|c| c.name == m.category) {
                if c.split != m.split {
                    warnings.push(format!(
                        "{}: category {} is {:?} in the procedural catalog; its split wins over the manifest's {:?}",
                        m.model_id, m.category, c.split, m.split
                    ));
                }
                m.split = c.split;
                m.domain = c.domain;
            }
            if m.material.finish.is_matte() {
                m.material.finish = finish_of(&m.category);
            }
            self.assets.push(m);
        }
        warnings
    }

    /// The collider of a model; asset colliders are computed once and cached.
    pub fn collider(&self, model: &ObjectModel) -> Option<SharedShape> {
        if matches!(model.source, ModelSource::Procedural { .. }) {
            return model.own_collider();
        }
        let mut cache = self.colliders.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = cache.get(&model.model_id) {
            return Some(s.clone());
        }
        let s = model.own_collider()?;
        cache.insert(model.model_id.clone(), s.clone());
        Some(s)
    }

    /// The procedural categories.
    pub fn categories(&self) -> &[Category] {
        &self.categories
    }

    /// The articulated fixtures' part categories (`drawer_front`, `cabinet_door`, `fridge_door`):
    /// built by layouts with their fixtures, never drawn from a pool, so not among
    /// [`Catalog::category_names`].
    pub fn part_categories(&self) -> &[Category] {
        &self.parts
    }

    /// The model `variant` of an articulated fixture's part.
    pub fn part(&self, kind: parts::PartKind, variant: u64) -> ObjectModel {
        build_procedural(&self.parts[kind as usize], variant)
    }

    /// The asset models.
    pub fn assets(&self) -> &[ObjectModel] {
        &self.assets
    }

    /// All category names (procedural and asset), sorted, with domain and split.
    pub fn category_names(&self) -> Vec<(String, Domain, posebench_core::Split)> {
        let mut out: Vec<_> =
            self.categories.iter().map(|c| (c.name.to_owned(), c.domain, c.split)).collect();
        for a in &self.assets {
            if !out.iter().any(|(n, _, _)| *n == a.category) {
                out.push((a.category.clone(), a.domain, a.split));
            }
        }
        out.sort();
        out
    }

    /// The names of the categories of `split` (procedural and asset), sorted.
    pub fn categories_of(&self, split: posebench_core::Split) -> Vec<String> {
        self.category_names().into_iter().filter(|(_, _, s)| *s == split).map(|(n, _, _)| n).collect()
    }

    /// Builds the model `category#variant` (procedural) or returns an asset model of that category
    /// (the variant picks among the category's assets). Where a category has both, one variant in
    /// four is a real asset.
    pub fn model(&self, category: &str, variant: u64) -> Result<ObjectModel, UnknownCategory> {
        let of_category: Vec<&ObjectModel> = self.assets.iter().filter(|a| a.category == category).collect();
        let procedural = self.categories.iter().chain(&self.parts).find(|c| c.name == category);
        match (procedural, of_category.is_empty()) {
            (Some(c), true) => Ok(build_procedural(c, variant)),
            (Some(c), false) if !variant.is_multiple_of(4) => Ok(build_procedural(c, variant)),
            (_, false) => Ok(of_category[((variant / 4) % of_category.len() as u64) as usize].clone()),
            (None, true) => Err(UnknownCategory(category.to_owned())),
        }
    }

    /// Rebuilds a model from its id (`category#variant`, or an asset's id).
    pub fn model_by_id(&self, model_id: &str) -> Result<ObjectModel, UnknownCategory> {
        if let Some(a) = self.assets.iter().find(|a| a.model_id == model_id) {
            return Ok(a.clone());
        }
        let (cat, variant) = model_id.split_once('#').ok_or_else(|| UnknownCategory(model_id.to_owned()))?;
        let variant: u64 = variant.parse().map_err(|_| UnknownCategory(model_id.to_owned()))?;
        self.model(cat, variant)
    }
}

/// The surface finish of a category's objects (what a depth sensor sees of them): bare-metal
/// cookware, cans, cutlery and tools; glazed ceramic and glossy plastic; glass. Everything else is
/// matte (card, paper, wood, fabric, produce, matte plastic). A real asset keeps a finish its file
/// states (a glTF base colour with alpha under ½: transparent) and otherwise takes its category's.
pub fn finish_of(category: &str) -> Finish {
    match category {
        "can" | "tuna_can" | "cooking_pot" | "frying_pan" | "fork" | "knife" | "spoon" | "ladle"
        | "whisk" | "wrench" | "pliers" | "gas_cylinder" | "drum" => Finish::Metal,
        "bottle" | "jar" | "ketchup_bottle" | "spray_bottle" | "detergent_jug" | "jerrycan" | "mug"
        | "cup" | "plate" | "bowl" | "teapot" | "vase" | "salt_shaker" | "phone" | "remote" | "toy_block"
        | "candle" | "apple" => Finish::Glossy,
        "wine_glass" => Finish::Transparent,
        _ => Finish::Matte,
    }
}

fn build_procedural(c: &Category, variant: u64) -> ObjectModel {
    let mut rng = Rng::for_stage(variant, 0, c.name);
    let shape = (c.build)(&mut rng).centered();
    let mut mesh = shape.mesh;
    if mesh.normals.len() != mesh.positions_m.len() {
        mesh.compute_normals();
    }
    let base = *rng.pick(c.colors);
    let jitter = |x: f32, r: &mut Rng| (x * r.rangef(0.85, 1.15)).clamp(0.0, 1.0);
    let color = [jitter(base[0], &mut rng), jitter(base[1], &mut rng), jitter(base[2], &mut rng), 1.0];
    let size_m = mesh.size_m();
    ObjectModel {
        model_id: format!("{}#{variant}", c.name),
        category: c.name.to_owned(),
        domain: c.domain,
        split: c.split,
        symmetry: c.symmetry.canonical_label(),
        mesh,
        parts: shape.parts,
        decompose: false,
        size_m,
        material: Material {
            base_color_rgba: color,
            base_color_texture: None,
            density_kg_m3: c.density_kg_m3,
            friction: c.friction,
            restitution: c.restitution,
            finish: finish_of(c.name),
        },
        source: ModelSource::Procedural { variant },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use posebench_core::Split;
    use std::collections::BTreeSet;

    #[test]
    fn catalog_has_enough_categories_per_split_and_domain() {
        let cats = builtin_categories();
        assert!(cats.len() >= 60);
        let names: BTreeSet<_> = cats.iter().map(|c| c.name).collect();
        assert_eq!(names.len(), cats.len(), "names are unique");
        assert!(cats.iter().filter(|c| c.split == Split::ZeroShot).count() >= 30);
        assert!(cats.iter().filter(|c| c.split == Split::Train).count() >= 20);
        for d in Domain::ALL {
            assert!(cats.iter().filter(|c| c.domain == d).count() >= 10, "{d}");
        }
    }

    #[test]
    fn every_category_builds_valid_distinct_centred_meshes() {
        let catalog = Catalog::builtin();
        for c in catalog.categories() {
            let mut looks = Vec::new();
            for v in 0..5 {
                let m = catalog.model(c.name, v).unwrap();
                m.mesh.validate().unwrap_or_else(|e| panic!("{}: {e}", m.model_id));
                assert!(!m.parts.is_empty(), "{}: collider", m.model_id);
                let (lo, hi) = m.mesh.bounds().unwrap();
                for k in 0..3 {
                    assert!((lo[k] + hi[k]).abs() < 1e-4, "{}: not centred", m.model_id);
                    assert!(m.size_m[k] > 0.004 && m.size_m[k] < 0.7, "{}: size {:?}", m.model_id, m.size_m);
                }
                looks.push((m.size_m, m.material.base_color_rgba));
            }
            // Visibly different: 2 mm in some side, or a colour channel off by 0.05.
            for i in 0..5 {
                for j in 0..i {
                    let size = (0..3).any(|k| (looks[i].0[k] - looks[j].0[k]).abs() > 0.002);
                    let colour = (0..3).any(|k| (looks[i].1[k] - looks[j].1[k]).abs() > 0.05);
                    assert!(size || colour, "{}: variants {i} and {j} look the same", c.name);
                }
            }
            // Same id, same mesh.
            assert_eq!(
                catalog.model(c.name, 3).unwrap().mesh,
                catalog.model_by_id(&format!("{}#3", c.name)).unwrap().mesh
            );
        }
    }

    #[test]
    fn parts_are_panels_with_a_handle_in_front_and_in_no_pool() {
        let catalog = Catalog::builtin();
        let names: Vec<&str> = catalog.part_categories().iter().map(|c| c.name).collect();
        assert_eq!(names, parts::PART_CATEGORIES);
        assert_eq!(catalog.part(parts::PartKind::CabinetDoor, 3).model_id, "cabinet_door#3");
        assert_eq!(
            catalog.part(parts::PartKind::DrawerFront, 3).mesh,
            catalog.model("drawer_front", 3).unwrap().mesh
        );
        for name in parts::PART_CATEGORIES {
            assert!(catalog.category_names().iter().all(|(n, _, _)| n != name), "{name} in a pool");
            for v in 0..5 {
                let m = catalog.model(name, v).unwrap();
                m.mesh.validate().unwrap_or_else(|e| panic!("{}: {e}", m.model_id));
                assert!(m.own_collider().is_some());
                let t = if name == "drawer_front" {
                    parts::DRAWER_FRONT_THICKNESS_M
                } else {
                    parts::DOOR_THICKNESS_M
                };
                // Thin along z: the panel and its handle, nothing else.
                let depth = f64::from(m.size_m[2]);
                assert!((depth - t - parts::HANDLE_DEPTH_M).abs() < 1e-5, "{}: depth {depth}", m.model_id);
                // The handle is in front (+z): more vertices there than the panel's front face has.
                let front =
                    m.mesh.positions_m.iter().filter(|p| f64::from(p[2]) > depth / 2.0 - 1e-4).count();
                assert!(front >= 4, "{}: no handle face at +z", m.model_id);
                assert!(m.size_m[0] > 0.4 && m.size_m[1] > 0.12, "{}: {:?}", m.model_id, m.size_m);
            }
        }
    }
}
