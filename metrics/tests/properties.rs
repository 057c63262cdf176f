//! Property tests of the metric invariants (spec §3, §5): ADD-S ≤ ADD; zero error at identity;
//! invariance under every element of the listed symmetries; IoU(a, a) = 1 and symmetric; AUC
//! monotone in its thresholds.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::{OrientedBox, Pose, SymmetryGroup};
use posebench_metrics::add::{ModelPoints, box_surface_lattice};
use posebench_metrics::aggregate::PoseErrors;
use posebench_metrics::symmetry::group_elements;
use posebench_metrics::{
    AggregateOptions, InstanceRecord, RotErrorKind, aggregate, box_iou, instance_errors,
};
use proptest::prelude::*;

fn rotation() -> impl Strategy<Value = Rotation3<f64>> {
    (-3.1f64..3.1, -1.5f64..1.5, -3.1f64..3.1).prop_map(|(r, p, y)| Rotation3::from_euler_angles(r, p, y))
}

fn oriented_box() -> impl Strategy<Value = OrientedBox> {
    (rotation(), (-0.3f64..0.3, -0.3f64..0.3, 0.5f64..2.0), (0.02f64..0.4, 0.02f64..0.4, 0.02f64..0.4))
        .prop_map(|(r, (x, y, z), (a, b, c))| OrientedBox {
            pose: Pose::new(r, Vector3::new(x, y, z)),
            size_m: Vector3::new(a, b, c),
        })
}

fn group() -> impl Strategy<Value = SymmetryGroup> {
    prop::sample::select(SymmetryGroup::all())
}

proptest! {
    // A fixed seed: the same 256 cases on every machine, so CI cannot flake on a new random case
    // (change the seed locally to explore; keep any shrunk failure in properties.proptest-regressions).
    #![proptest_config(ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261212),
        .. ProptestConfig::default()
    })]

    #[test]
    fn adds_never_exceeds_add(gt in oriented_box(), pred in oriented_box()) {
        let model = ModelPoints::new(box_surface_lattice(&gt.size_m, 5)).unwrap();
        let add = model.add_m(&gt.pose, &pred.pose);
        let adds = model.adds_m(&gt.pose, &pred.pose);
        prop_assert!(adds <= add + 1e-12, "ADD-S {adds} > ADD {add}");
    }

    #[test]
    fn identity_has_zero_error_and_unit_iou(gt in oriented_box(), g in group()) {
        let e = instance_errors(&gt, &gt, g.canonical_label(), RotErrorKind::Benchmark);
        prop_assert!(e.rot_err_deg < 1e-5);
        prop_assert_eq!(e.trans_err_cm, 0.0);
        prop_assert!((e.iou - 1.0).abs() < 1e-9, "IoU(a, a) = {}", e.iou);
        let model = ModelPoints::new(box_surface_lattice(&gt.size_m, 5)).unwrap();
        prop_assert!(model.add_m(&gt.pose, &gt.pose) < 1e-15);
    }

    #[test]
    fn iou_is_symmetric_and_bounded(a in oriented_box(), b in oriented_box()) {
        let ab = box_iou(&a, &b);
        let ba = box_iou(&b, &a);
        prop_assert!((0.0..=1.0 + 1e-12).contains(&ab));
        prop_assert!((ab - ba).abs() < 1e-9, "IoU(a,b) = {ab}, IoU(b,a) = {ba}");
    }

    #[test]
    fn errors_are_invariant_under_every_symmetry_element(gt in oriented_box(), pred in oriented_box(), g in group(), k in 0usize..200) {
        let elements = group_elements(g);
        let element = elements[k % elements.len()];
        // A symmetric object's box must be symmetric too: equalise the sides the group permutes.
        let mut gt = gt;
        let mut pred = pred;
        let s = gt.size_m.max();
        if matches!(g, SymmetryGroup::Cube | SymmetryGroup::Any) {
            gt.size_m = Vector3::repeat(s);
            pred.size_m = Vector3::repeat(pred.size_m.max());
        }
        let equalise = |b: &mut OrientedBox, axis: usize| {
            let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
            let m = b.size_m[i].max(b.size_m[j]);
            b.size_m[i] = m;
            b.size_m[j] = m;
        };
        if let SymmetryGroup::SquarePyramid(a) | SymmetryGroup::SquareTube(a) | SymmetryGroup::Cone(a) | SymmetryGroup::Cylinder(a) = g {
            equalise(&mut gt, a.index());
            equalise(&mut pred, a.index());
        }
        let moved = OrientedBox { pose: Pose::new(Rotation3::from_matrix_unchecked(pred.pose.rotation.matrix() * element), pred.pose.translation_m), ..pred };
        let label = g.canonical_label();
        for kind in [RotErrorKind::Benchmark, RotErrorKind::Precise] {
            let a = instance_errors(&gt, &pred, label, kind);
            let b = instance_errors(&gt, &moved, label, kind);
            prop_assert!((a.rot_err_deg - b.rot_err_deg).abs() < 1e-6, "{g} {kind:?}: {} vs {}", a.rot_err_deg, b.rot_err_deg);
            prop_assert!((a.iou - b.iou).abs() < 1e-9, "{g}: IoU {} vs {}", a.iou, b.iou);
        }
    }

    #[test]
    fn accuracy_curves_are_monotone(values in prop::collection::vec((0.0f64..30.0, 0.0f64..12.0, 0.0f64..1.0), 1..60), shift in 0.0f64..2.0) {
        let recs = |d: f64| -> Vec<InstanceRecord<u8>> {
            values.iter().map(|&(deg, cm, iou)| InstanceRecord { class: 0, errors: Some(PoseErrors { rot_err_deg: deg + d, trans_err_cm: cm + d, iou: (iou - d / 4.0).max(0.0) }), detect_score: None }).collect()
        };
        let better = aggregate(&recs(0.0), &AggregateOptions::default()).class_means;
        let worse = aggregate(&recs(shift), &AggregateOptions::default()).class_means;
        for k in 0..3 {
            prop_assert!(worse.iou_auc[k] <= better.iou_auc[k]);
            prop_assert!(better.iou_acc[k] >= worse.iou_acc[k]);
        }
        for k in 0..4 {
            prop_assert!(worse.vus[k] <= better.vus[k]);
        }
        prop_assert!(worse.deg_auc <= better.deg_auc && worse.sht_auc <= better.sht_auc);
        // Tighter thresholds never pass more — up to one cell of the coarser grid, since the reference
        // integrates AUC@25 on a 0.075 grid (10 cells, weight 0.1 each) and AUC@50 on a 0.005 one
        // (0.01 each): a lone IoU of 0.9617 gives AUC@25 0.9 but AUC@50 0.923. 5°2cm ≤ 5°5cm ≤ 10°5cm.
        prop_assert!(better.iou_auc[2] <= better.iou_auc[1] + 0.01 + 1e-12 && better.iou_auc[1] <= better.iou_auc[0] + 0.1 + 1e-12,
            "AUC@25 {} AUC@50 {} AUC@75 {}", better.iou_auc[0], better.iou_auc[1], better.iou_auc[2]);
        prop_assert!(better.vus[0] <= better.vus[1] + 1e-12 && better.vus[1] <= better.vus[3] + 1e-12);
    }
}

#[test]
fn calibration_never_increases_the_error() {
    let gt = Rotation3::from_euler_angles(0.3, 0.2, -0.5).into_inner();
    for g in SymmetryGroup::all() {
        for (k, e) in group_elements(g).iter().enumerate().step_by(7) {
            let pred: Matrix3<f64> =
                Rotation3::from_euler_angles(0.31 + k as f64 * 0.01, 0.2, -0.4).into_inner() * e;
            let gt_box = OrientedBox {
                pose: Pose::new(Rotation3::from_matrix_unchecked(gt), Vector3::z()),
                size_m: Vector3::repeat(0.1),
            };
            let pred_box = OrientedBox {
                pose: Pose::new(Rotation3::from_matrix_unchecked(pred), Vector3::z()),
                ..gt_box
            };
            let cal = instance_errors(&gt_box, &pred_box, g.canonical_label(), RotErrorKind::Benchmark);
            let raw = posebench_metrics::rotation::geodesic_deg(&gt, &pred);
            assert!(cal.rot_err_deg <= raw + 1e-9, "{g}");
        }
    }
}
