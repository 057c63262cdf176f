//! `flow`: an OMNI-PoseX-style predictor (`shared/notes/so3-flow.md`): a PointNet++ geometry stream
//! and a semantic stream fused by FiLM, box-centre and size regression, and rotation by flow matching
//! on SO(3) integrated with Heun's method from uniformly drawn starts, several hypotheses merged into
//! one rotation with a confidence.
//!
//! Frames ([`Frame`]): the network works either in a gravity-aligned frame F known from the camera
//! calibration (`world_from_camera`, as a robot has: z up, x the horizontal direction the camera looks
//! along), or — the committed model — in the frame of the training-free `geometric` box, where it
//! learns the box's labelling and residuals and [`refine`] snaps its rotation to the box's axis
//! permutations ([`Relabel`]: all of them, or — the committed setting — only those that decide whether
//! the object stands or lies, with the hypotheses' agreement on that as the confidence). Points are
//! centred on their centroid and scaled by their radius; translation is predicted as an offset from
//! the prior box's centre in radii, size as ln(size / [`size_reference`]).
//!
//! The semantic stream ([`semantic_features`]): the category text as hashed character trigrams (so
//! that an unseen `ketchup_bottle` shares features with a seen `bottle`), plus mean and spread of the
//! masked RGB — the mask-pooled stand-in for DINO features, which no model hub provides here.

//! Files: [`config`] (the configuration), [`input`] (what the network sees), [`net`] (the network),
//! [`so3`] (paths, integration, merging), [`refine`] (snapping in the fitted frame), [`predictor`]
//! (the predictor), [`train`] (the training loop).

pub mod config;
pub mod data;
pub mod input;
pub mod net;
pub mod predictor;
pub mod refine;
pub mod so3;
pub mod train;

pub use config::*;
pub use input::*;
pub use predictor::*;
pub use refine::*;
pub use so3::PathKind;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::PredictError;
    use candle_core::Device;
    use nalgebra::{Rotation3, Vector3};
    use posebench_core::rng::Rng;

    fn cube_points() -> Vec<Vector3<f64>> {
        let mut rng = Rng::new(4);
        (0..600)
            .map(|_| {
                Vector3::new(rng.range(-0.03, 0.03), rng.range(-0.03, 0.03), 0.8 + rng.range(-0.03, 0.03))
            })
            .collect()
    }

    #[test]
    fn inputs_are_centred_scaled_and_grouped() {
        let cfg = FlowConfig::plain();
        let inp = input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
            .unwrap();
        assert_eq!(inp.grouped.len(), cfg.groups * cfg.group_size * 3);
        assert_eq!(inp.centres.len(), cfg.groups * 3);
        assert!((inp.centroid_f_m - Vector3::new(0.0, 0.0, 0.8)).norm() < 0.005);
        // Every grouped offset lies within the ball (divided by its radius).
        assert!(
            inp.grouped.chunks(3).all(|o| (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt() <= 1.0 + 1e-5)
        );
        assert_eq!(inp.prior.centre_f_m, inp.centroid_f_m);
        let few =
            input_from_points(&cube_points()[..5], Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 9);
        assert!(matches!(few, Err(PredictError::TooFewPoints { instance_id: 9, .. })));
    }

    #[test]
    fn an_input_in_another_frame_is_the_input_built_in_that_frame() {
        let cfg = FlowConfig {
            sa2: Some(SaLevel { groups: 16, group_size: 8, ball_radius: 0.6 }),
            ..FlowConfig::plain()
        };
        let f = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let w_from_f = Rotation3::from_euler_angles(-0.7, 0.4, 2.0);
        let sem = vec![0.5; SEMANTIC_DIM];
        let direct = input_from_points(&cube_points(), w_from_f * f, sem.clone(), &cfg, 1).unwrap();
        let turned = input_from_points(&cube_points(), f, sem, &cfg, 1).unwrap().in_frame(&w_from_f);
        let close =
            |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4);
        assert!(close(&direct.points, &turned.points));
        assert!(close(&direct.grouped, &turned.grouped), "the same groups, their offsets turned");
        assert!(close(&direct.centres, &turned.centres));
        assert_eq!(direct.level2.index, turned.level2.index);
        assert!(close(&direct.level2.offsets, &turned.level2.offsets));
        assert!(close(&direct.level2.centres, &turned.level2.centres));
        assert!((direct.centroid_f_m - turned.centroid_f_m).norm() < 1e-9);
        assert!((direct.f_from_camera.matrix() - turned.f_from_camera.matrix()).norm() < 1e-9);
        // (The angle of a rotation to itself: its product's trace may round above 3.)
        let self_angle = so3::angle(&direct.f_from_camera, &turned.f_from_camera);
        assert!(self_angle < 1e-7, "{self_angle}");
    }

    #[test]
    fn a_refiner_learns_residuals_of_perturbed_estimates_and_composes_onto_them() {
        let cfg = FlowConfig {
            points: 64,
            groups: 16,
            group_size: 8,
            rotation: RotationHead::Regression6d,
            stage: Stage::Refine,
            ..FlowConfig::plain()
        };
        let truth = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.4);
        let sample = train::TrainSample {
            input: input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
                .unwrap(),
            rotation_f: truth,
            centre_f_m: Vector3::new(0.01, 0.0, 0.8),
            size_m: Vector3::repeat(0.06),
            symmetry: posebench_core::SymLabel::NONE,
            category: "tea_box".into(),
        };
        let mut rng = Rng::new(8);
        let angles: Vec<f64> = (0..200)
            .map(|_| {
                let p = train::perturbed(&sample, &mut rng, 30.0);
                // The target is the truth seen from the estimate, the centre carried along.
                let estimate = truth * p.rotation_f.inverse();
                assert!((estimate * p.centre_f_m - sample.centre_f_m).norm() < 1e-12);
                assert!((estimate * p.input.f_from_camera).matrix().relative_eq(
                    sample.input.f_from_camera.matrix(),
                    1e-9,
                    1e-9
                ));
                so3::angle(&p.rotation_f, &Rotation3::identity()).to_degrees()
            })
            .collect();
        assert!(angles.iter().all(|a| *a <= 30.0 + 1e-9), "never beyond perturb_deg");
        let mean = angles.iter().sum::<f64>() / 200.0;
        assert!((12.0..18.0).contains(&mean), "a uniform angle up to 30°: {mean}");
        // A pass composes the residual onto the estimate and carries its box back.
        let (_, net) = train::fresh(&cfg, 5).unwrap();
        let est = (truth, 0.7, Vector3::new(0.0, 0.0, 0.8), Vector3::repeat(0.05));
        let out = refine_pass(&net, &cfg, &[&sample.input], &[est], &[]).unwrap()[0];
        let turned = sample.input.in_frame(&truth.inverse());
        let mut rngs = vec![Rng::for_stage(cfg.seed, 0, "refine")];
        let (r_w, _, t_w, s_w) = estimate_f(&net, &cfg, &[&turned], &mut rngs, None).unwrap()[0];
        assert!((out.0.matrix() - (truth * r_w).matrix()).norm() < 1e-9);
        assert!((out.2 - truth * t_w).norm() < 1e-9);
        assert_eq!((out.1, out.3), (0.7, s_w), "the estimate's confidence, the refiner's size");
        // With views, the network refines from each start turned off the estimate, and the
        // refined rotations of the largest cluster are averaged: the merge of single-start passes.
        let views = view_offsets(4, 10.0);
        assert_eq!(views[0], Rotation3::identity());
        for v in &views[1..] {
            assert!((so3::angle(v, &Rotation3::identity()).to_degrees() - 10.0).abs() < 1e-9);
        }
        let single: Vec<_> = views
            .iter()
            .map(|v| {
                refine_pass(&net, &cfg, &[&sample.input], &[(est.0 * v, est.1, est.2, est.3)], &[]).unwrap()
                    [0]
            })
            .collect();
        let (merged, _) = so3::merge(&single.iter().map(|e| e.0).collect::<Vec<_>>(), 15f64.to_radians());
        let viewed = refine_pass(&net, &cfg, &[&sample.input], &[est], &views).unwrap()[0];
        // (One batch of four through the f32 network, not four of one: equal to f32 rounding.)
        assert!(so3::angle(&viewed.0, &merged) < 1e-5, "{}", so3::angle(&viewed.0, &merged));
        assert_eq!(viewed.1, 0.7);
        assert!(viewed.3.iter().all(|x| x.is_finite() && *x > 0.0), "{}", viewed.3);
    }

    #[test]
    fn a_geometric_prior_becomes_features_the_heads_refine() {
        let cfg = FlowConfig { prior: Prior::Geometric, ..FlowConfig::plain() };
        let mut inp =
            input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
                .unwrap();
        let prior = PriorBox {
            centre_f_m: inp.centroid_f_m + Vector3::new(0.0, 0.0, 0.01),
            size_m: Vector3::new(0.06, 0.06, 0.06),
            rotation_f: Some(Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3)),
        };
        set_prior(&mut inp, Some(prior));
        assert_eq!(inp.semantic.len(), cfg.semantic_dim());
        let f = &inp.semantic[SEMANTIC_DIM..];
        assert!((f64::from(f[2]) - 0.01 / inp.radius_m).abs() < 1e-5);
        assert!((f64::from(f[3]) - (0.06 / inp.radius_m).ln()).abs() < 1e-5);
        assert!((f64::from(f[6]) - 0.3f64.cos()).abs() < 1e-6);
        // A model with the prior takes the wider semantic input.
        let (_, net) = train::fresh(&cfg, 1).unwrap();
        let z = net.encode(&batch(&[&inp]), &Device::Cpu).unwrap();
        assert_eq!(z.dims(), &[1, net::Z_DIM]);
    }

    #[test]
    fn text_dropout_trains_a_textless_pathway_and_unseen_names_can_drop_their_text() {
        let cfg = FlowConfig { points: 64, groups: 16, group_size: 8, hypotheses: 2, ..FlowConfig::plain() };
        let stats = [0.5, 0.4, 0.3, 0.1, 0.1, 0.1];
        let mut sem = semantic_features("tea box", stats);
        drop_text(&mut sem);
        assert!(sem[..TEXT_BUCKETS].iter().all(|x| *x == 0.0));
        assert_eq!(&sem[TEXT_BUCKETS..], &stats, "the colour features stay");
        let samples: Vec<train::TrainSample> = (0..4)
            .map(|i| train::TrainSample {
                input: input_from_points(
                    &cube_points(),
                    Rotation3::identity(),
                    semantic_features(["tea box", "book"][i % 2], stats),
                    &cfg,
                    i as u32,
                )
                .unwrap(),
                rotation_f: Rotation3::from_axis_angle(&Vector3::z_axis(), 0.2 * i as f64),
                centre_f_m: Vector3::new(0.0, 0.0, 0.8),
                size_m: Vector3::repeat(0.06),
                symmetry: posebench_core::SymLabel::NONE,
                category: "tea_box".into(),
            })
            .collect();
        let curve = |text_dropout: f64, rotation_weight: f64| {
            let tc = train::TrainConfig {
                steps: 25,
                batch: 4,
                draws: 2,
                lr: 1e-3,
                seed: 3,
                text_dropout,
                data_fraction: 1.0,
                leave_out_categories: Vec::new(),
                perturb_deg: 0.0,
                rotation_weight,
            };
            let (varmap, net) = train::fresh(&cfg, 5).unwrap();
            train::train(&varmap, &net, &cfg, &samples, &tc, &mut |_| {}).unwrap()
        };
        assert_eq!(curve(0.5, 1.0), curve(0.5, 1.0), "deterministic given the seed");
        assert_ne!(curve(0.0, 1.0), curve(0.5, 1.0), "dropped text must change what the network sees");
        // The rotation weight scales the rotation term of the optimised loss: the weights move
        // otherwise, and the logged loss is the weighted sum.
        let (one, ten) = (curve(0.5, 1.0), curve(0.5, 10.0));
        assert_ne!(one, ten, "the rotation weight must change the training");
        assert!(
            ten[0].rotation_loss.is_finite() && ten[0].loss > one[0].loss,
            "the logged loss is the weighted one"
        );
        let (_, net) = train::fresh(&cfg, 5).unwrap();
        let p = FlowPredictor::from_net(net, cfg).with_vocabulary(vec!["tea_box".into(), "book".into()]);
        assert!(!p.is_unseen("tea_box") && p.is_unseen("teapot"));
    }

    #[test]
    fn cover_grows_the_heads_box_to_the_points_along_the_estimated_axes() {
        let cfg = FlowConfig { box_source: BoxSource::Cover, ..FlowConfig::plain() };
        assert_eq!(cfg.uses_fit(), None, "cover uses no fit: it is a `flow` variant");
        // The cube's points span ±3 cm about (0, 0, 0.8); the heads' box is 2 cm and off-centre in x.
        let inp = input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
            .unwrap();
        let small = (Rotation3::identity(), 0.9, Vector3::new(0.01, 0.0, 0.8), Vector3::repeat(0.02));
        let (_, _, t, s) = refine(&cfg, &inp, small);
        for a in 0..3 {
            assert!(s[a] > 0.05 && s[a] < 0.062, "axis {a}: {s}");
            assert!(t[a] - s[a] / 2.0 <= -0.028 + [0.0, 0.0, 0.8][a], "covers the low side: {t} {s}");
        }
        // A box larger than the points stays as the heads gave it.
        let big = (Rotation3::identity(), 0.9, Vector3::new(0.0, 0.0, 0.8), Vector3::repeat(0.2));
        assert_eq!(refine(&cfg, &inp, big), big);
        // Along a turned estimate, the extents are measured along its axes.
        let turned = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4);
        let (_, _, _, s) =
            refine(&cfg, &inp, (turned, 0.9, Vector3::new(0.0, 0.0, 0.8), Vector3::repeat(0.01)));
        assert!(s.x > 0.062 && s.y > 0.062, "wider than the cube along its diagonals: {s}");
        let learned = FlowConfig::plain();
        assert_eq!(refine(&learned, &inp, small), small, "learned: the heads' box as it is");
    }

    #[test]
    fn the_cube_group_has_24_proper_signed_permutations() {
        let ps = axis_permutations();
        assert_eq!(ps.len(), 24);
        for (i, a) in ps.iter().enumerate() {
            assert!((a.matrix().determinant() - 1.0).abs() < 1e-12);
            assert!(a.matrix().iter().all(|x| *x == 0.0 || x.abs() == 1.0));
            assert!(ps[i + 1..].iter().all(|b| so3::angle(a, b) > 1.0));
        }
    }

    /// An input in the frame of a fitted box with this centre and these extents.
    fn fitted_input(cfg: &FlowConfig, centre: Vector3<f64>, size: Vector3<f64>) -> ObjectInput {
        let mut inp =
            input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], cfg, 1)
                .unwrap();
        inp.prior = PriorBox { centre_f_m: centre, size_m: size, rotation_f: Some(Rotation3::identity()) };
        inp.in_fitted_frame = true;
        inp
    }

    #[test]
    fn snapping_keeps_the_fit_and_relabels_its_extents() {
        let cfg = FlowConfig {
            frame: Frame::Geometric,
            refine: Refine::Snap,
            box_source: BoxSource::Fitted,
            ..FlowConfig::plain()
        };
        let centre = Vector3::new(0.1, 0.0, 1.0);
        let mut inp = fitted_input(&cfg, centre, Vector3::new(0.2, 0.1, 0.05));
        let quarter = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        // The size target is along the box's axes: object x (0.1) lies along its y.
        let truth = Vector3::new(0.1, 0.2, 0.05);
        assert!((size_target(&inp, &quarter, &truth) - Vector3::new(0.2, 0.1, 0.05)).norm() < 1e-12);
        let near = quarter * so3::exp(&Vector3::new(0.05, -0.08, 0.06));
        // Learned extents along the box's axes x, y, z.
        let learned = (Vector3::new(0.11, 0.02, 0.98), Vector3::new(0.3, 0.5, 0.04));
        // Fitted: the rotation becomes the permutation, the extents follow it (object x lies along the
        // box's y, object y along its x), the centre is the fit's.
        let (r, _, t, s) = refine(&cfg, &inp, (near, 0.9, learned.0, learned.1));
        assert!(so3::angle(&r, &quarter) < 1e-12);
        assert_eq!(t, centre);
        assert_eq!(s, truth);
        // Completed: a larger learned extent grows the box away from the camera (+x here), except
        // along the support normal (the box's y: 0.5 is ignored).
        let cfg_c = FlowConfig { box_source: BoxSource::Completed, ..cfg.clone() };
        let (_, _, t, s) = refine(&cfg_c, &inp, (near, 0.9, learned.0, learned.1));
        assert!((s - Vector3::new(0.1, 0.3, 0.05)).norm() < 1e-12);
        assert!((t - (centre + Vector3::new(0.05, 0.0, 0.0))).norm() < 1e-12);
        // Hypotheses that disagree keep the fit's labelling.
        let cfg_g = FlowConfig { min_confidence: 0.95, ..cfg.clone() };
        let (r, _, _, s) = refine(&cfg_g, &inp, (near, 0.9, learned.0, learned.1));
        assert_eq!((r, s), (Rotation3::identity(), Vector3::new(0.2, 0.1, 0.05)));
        // Beyond the snap radius, or without the fitted frame, the network's rotation stands.
        let far = quarter * so3::exp(&Vector3::new(0.4, 0.0, 0.0));
        assert_eq!(refine(&cfg, &inp, (far, 0.9, learned.0, learned.1)).0, far);
        inp.in_fitted_frame = false;
        assert_eq!(refine(&cfg, &inp, (near, 0.9, learned.0, learned.1)).0, near);
    }

    #[test]
    fn up_axis_relabelling_tips_only_boxes_elongated_along_the_new_up() {
        let cfg = FlowConfig {
            frame: Frame::Geometric,
            refine: Refine::Snap,
            box_source: BoxSource::Fitted,
            relabel: Relabel::UpAxis,
            ..FlowConfig::plain()
        };
        // The fit: 0.2 along x (its footprint's long side), 0.1 high (y), 0.05 deep.
        let fitted = Vector3::new(0.2, 0.1, 0.05);
        let inp = fitted_input(&cfg, Vector3::new(0.0, 0.0, 1.0), fitted);
        let wobble = so3::exp(&Vector3::new(0.03, -0.02, 0.04));
        let head = (Vector3::zeros(), Vector3::repeat(0.1));
        // Lying: the object's y along the box's x (0.2, the longest extent) — accepted.
        let lying = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let (r, _, _, s) = refine(&cfg, &inp, (lying * wobble, 0.9, head.0, head.1));
        assert!(so3::angle(&r, &lying) < 1e-12);
        assert_eq!(s, Vector3::new(0.1, 0.2, 0.05));
        // Standing, turned a quarter about its up axis: the fit's own labelling is kept.
        let turned = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let (r, _, _, s) = refine(&cfg, &inp, (turned * wobble, 0.9, head.0, head.1));
        assert_eq!((r, s), (Rotation3::identity(), fitted));
        // Lying along the box's z (0.05, shorter than the height): no tip once tip_ratio asks for
        // an up extent at least as long as the others; the same for the x tip at tip_ratio 2.5.
        let onto_z = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        assert!(so3::angle(&refine(&cfg, &inp, (onto_z, 0.9, head.0, head.1)).0, &onto_z) < 1e-12);
        let strict = FlowConfig { tip_ratio: 1.0, ..cfg.clone() };
        assert_eq!(refine(&strict, &inp, (onto_z, 0.9, head.0, head.1)).0, Rotation3::identity());
        assert!(so3::angle(&refine(&strict, &inp, (lying, 0.9, head.0, head.1)).0, &lying) < 1e-12);
        let stricter = FlowConfig { tip_ratio: 2.5, ..cfg.clone() };
        assert_eq!(refine(&stricter, &inp, (lying, 0.9, head.0, head.1)).0, Rotation3::identity());
        // The confidence counts hypotheses by the axis the object's y lies along, whatever their
        // turn about it: three of four put y along the box's x here.
        let hs = [lying, lying * so3::exp(&Vector3::new(0.0, 2.0, 0.0)), lying * wobble, turned];
        assert!((up_axis_agreement(&hs, &lying) - 0.75).abs() < 1e-12);
        let gated = FlowConfig { min_confidence: 0.8, ..cfg.clone() };
        assert_eq!(refine(&gated, &inp, (lying, 0.75, head.0, head.1)).0, Rotation3::identity());
    }

    #[test]
    fn a_saved_model_carries_its_fit_and_an_old_one_gets_the_legacy_fit() {
        use crate::geometric::Geometric;
        let cfg = FlowConfig { frame: Frame::Geometric, ..FlowConfig::plain() };
        assert_eq!(cfg.fit, Geometric::default());
        // Saved with its fit: read back as saved.
        let custom =
            FlowConfig { fit: Geometric { max_tilt_deg: 10.0, ..Geometric::default() }, ..cfg.clone() };
        let meta = serde_json::json!({ "model": custom });
        assert_eq!(config_from_meta(&meta).unwrap(), custom);
        // Saved before the fit was recorded: the fit it was trained against.
        let mut old = serde_json::to_value(&cfg).unwrap();
        old.as_object_mut().unwrap().remove("fit");
        let read = config_from_meta(&serde_json::json!({ "model": old })).unwrap();
        assert_eq!(read, FlowConfig { fit: Geometric::legacy(), ..cfg });
        assert_ne!(Geometric::legacy(), Geometric::default());
        // A bad fit field is named.
        let mut bad = serde_json::to_value(&custom).unwrap();
        bad["fit"]["support"] = "lowest".into();
        let e = config_from_meta(&serde_json::json!({ "model": bad })).unwrap_err();
        assert!(e.contains("model") && e.contains("lowest"), "{e}");
    }

    #[test]
    fn flow_set_changes_inference_fields_and_names_what_is_wrong() {
        let mut cfg = FlowConfig::plain();
        for kv in [
            "refine=snap",
            "box=completed",
            "snap_deg=180",
            "min_confidence=0.5",
            "relabel=up_axis",
            "unseen_text=drop",
            "steps=3",
        ] {
            cfg.set_inference(kv).unwrap();
        }
        assert_eq!(cfg.refine, Refine::Snap);
        assert_eq!(cfg.box_source, BoxSource::Completed);
        assert_eq!(cfg.relabel, Relabel::UpAxis);
        assert_eq!(cfg.unseen_text, UnseenText::Drop);
        assert_eq!((cfg.snap_deg, cfg.min_confidence, cfg.steps), (180.0, 0.5, 3));
        let before = cfg.clone();
        let e = cfg.set_inference("box=huge").unwrap_err();
        assert!(e.contains("box=huge") && e.contains("learned"), "{e}");
        let e = cfg.set_inference("points=64").unwrap_err();
        assert!(e.contains("`points` is not an inference setting"), "{e}");
        let e = cfg.set_inference("refine").unwrap_err();
        assert!(e.contains("KEY=VALUE"), "{e}");
        assert_eq!(cfg, before, "a refused setting changes nothing");
    }

    #[test]
    fn warm_start_is_set_by_name_or_in_full_and_checked() {
        let mut cfg = FlowConfig::plain();
        assert_eq!(cfg.warm_start, None);
        cfg.set_inference("warm_start=true").unwrap();
        assert_eq!(cfg.warm_start, Some(WarmStart::default()));
        cfg.set_inference(r#"warm_start={"t": 0.3, "steps": 4}"#).unwrap();
        assert_eq!(cfg.warm_start, Some(WarmStart { t: 0.3, steps: 4 }));
        for bad in [r#"warm_start={"t": 1.0, "steps": 1}"#, r#"warm_start={"t": 0.5, "steps": 0}"#] {
            assert!(cfg.set_inference(bad).unwrap_err().contains("0 < t < 1"), "{bad}");
        }
        let e = cfg.set_inference(r#"warm_start={"t": 0.5}"#).unwrap_err();
        assert!(e.contains("steps"), "{e}");
        cfg.set_inference("warm_start=false").unwrap();
        assert_eq!(cfg, FlowConfig::plain());
    }

    #[test]
    fn a_regressed_rotation_refuses_the_flows_integration_settings() {
        let mut cfg = FlowConfig { rotation: RotationHead::Regression6d, ..FlowConfig::plain() };
        let before = cfg.clone();
        for kv in ["steps=3", "hypotheses=4", "warm_start=true"] {
            let e = cfg.set_inference(kv).unwrap_err();
            assert!(e.contains("regression6d") && e.contains(kv.split('=').next().unwrap()), "{e}");
            assert!(e.contains(&format!("{kv:?}")), "the setting as given: {e}");
        }
        cfg.set_inference("unseen_text=drop").unwrap();
        assert_eq!(cfg, FlowConfig { unseen_text: UnseenText::Drop, ..before });
    }

    #[test]
    fn flow_set_refuses_zero_steps_or_hypotheses() {
        let mut cfg = FlowConfig::plain();
        assert!(cfg.set_inference("steps=0").unwrap_err().contains("at least 1"));
        assert!(cfg.set_inference("hypotheses=0").unwrap_err().contains("at least 1"));
        assert_eq!(cfg, FlowConfig::plain());
    }
}
