//! What a procedural category is, and the canonical frames the categories document.

use crate::rng::Rng;
use crate::shapes::Shape;
use posebench_core::{Domain, SymmetryGroup};

/// Boxes: the frame of a printed carton.
pub(super) const BOX_FRAME: &str = "y up; +z front (largest face, the label); +x to the right";
/// Bodies of revolution.
pub(super) const ROUND_FRAME: &str =
    "y up along the axis of revolution; +z front (label side, not geometric)";
/// Objects with a handle (mugs, jugs).
pub(super) const HANDLE_FRAME: &str = "y up; handle towards +x; +z front";

/// One procedural category.
pub struct Category {
    /// Name (the open-vocabulary text).
    pub name: &'static str,
    /// The domain it is most at home in.
    pub domain: Domain,
    /// Train or zero-shot.
    pub split: posebench_core::Split,
    /// Geometric symmetry of every instance.
    pub symmetry: SymmetryGroup,
    /// The canonical frame: y is up; this says what +z (front) and +x are.
    pub frame: &'static str,
    /// Density, kg/m³ (effective, for a filled product).
    pub density_kg_m3: f32,
    /// Friction coefficient.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
    /// Palette of base colours (linear RGB); an instance picks one and jitters it.
    pub colors: &'static [[f32; 3]],
    /// The parametric generator of an instance, from its variant's random stream.
    pub(crate) build: fn(&mut Rng) -> Shape,
}
