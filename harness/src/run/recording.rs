//! `recording.mcap`: a run as Foxglove reads it. Per scene and camera: `foxglove.RawImage` for RGB
//! (`rgb8`) and depth (`32FC1`, metres), `foxglove.CameraCalibration`, `foxglove.FrameTransform`
//! (`world` → camera), and `foxglove.SceneUpdate` with the ground-truth and predicted boxes (camera
//! frame), on channels `/<scene>/<camera>/…`, predictions under `/<scene>/<camera>/boxes/<predictor>`.
//! Messages are protobuf with the schemas foxglove ships; zstd-compressed chunks.

use foxglove::Encode;
use foxglove::messages::{
    CameraCalibration, Color, CubePrimitive, FrameTransform, Pose as FgPose, Quaternion, RawImage,
    SceneEntity, SceneUpdate, Vector3 as FgVector3,
};
use mcap::records::MessageHeader;
use nalgebra::{UnitQuaternion, Vector3};
use posebench_core::{CameraIntrinsics, Pose};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// An open recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    /// Log time of the current frame, ns.
    pub time_ns: u64,
}

/// A failure to record.
#[derive(Debug, thiserror::Error)]
#[error("recording: {0}")]
pub struct RecordError(String);

fn err(e: impl std::fmt::Display) -> RecordError {
    RecordError(e.to_string())
}

fn fg_pose(p: &Pose) -> FgPose {
    let q = UnitQuaternion::from_rotation_matrix(&p.rotation);
    let t = p.translation_m;
    FgPose {
        position: Some(FgVector3 { x: t.x, y: t.y, z: t.z }),
        orientation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
    }
}

/// A box to draw: pose in the camera frame, size, colour, label.
pub struct BoxMarker<'a> {
    /// `camera_from_object`.
    pub camera_from_object: &'a Pose,
    /// Full sides, m.
    pub size_m: &'a Vector3<f64>,
    /// Entity id.
    pub id: String,
}

impl Recorder {
    /// Creates `path`.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| err(format!("{}: {e}", path.display())))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("posebench")
            .create(BufWriter::new(file))
            .map_err(err)?;
        Ok(Recorder {
            writer,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequence: 0,
            time_ns: 1_000_000_000,
        })
    }

    fn write<M: Encode>(&mut self, topic: &str, msg: &M) -> Result<(), RecordError> {
        let schema = M::get_schema().ok_or_else(|| err("message type without a schema"))?;
        let name: &'static str = Box::leak(schema.name.clone().into_boxed_str());
        let schema_id = match self.schemas.get(name) {
            Some(&id) => id,
            None => {
                let id = self.writer.add_schema(&schema.name, &schema.encoding, &schema.data).map_err(err)?;
                self.schemas.insert(name, id);
                id
            }
        };
        let channel_id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_channel(schema_id, topic, &M::get_message_encoding(), &BTreeMap::new())
                    .map_err(err)?;
                self.channels.insert(topic.to_owned(), id);
                id
            }
        };
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(1024));
        msg.encode(&mut buf).map_err(err)?;
        self.sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: self.time_ns,
            publish_time: self.time_ns,
        };
        self.writer.write_to_known_channel(&header, &buf).map_err(err)
    }

    /// Records one camera frame with its boxes.
    #[allow(clippy::too_many_arguments)]
    pub fn frame(
        &mut self,
        scene: &str,
        camera: &str,
        k: &CameraIntrinsics,
        world_from_camera: &Pose,
        rgb_hxwx3: &[u8],
        depth_hxw_m: &[f32],
        truth: &[BoxMarker<'_>],
        predictor: &str,
        predicted: &[BoxMarker<'_>],
    ) -> Result<(), RecordError> {
        let frame = format!("{scene}/{camera}");
        let (w, h) = (k.width_px, k.height_px);
        self.write(
            &format!("/{frame}/rgb"),
            &RawImage {
                frame_id: frame.clone(),
                width: w,
                height: h,
                encoding: "rgb8".into(),
                step: 3 * w,
                data: rgb_hxwx3.to_vec().into(),
                ..Default::default()
            },
        )?;
        let depth: Vec<u8> = depth_hxw_m.iter().flat_map(|d| d.to_le_bytes()).collect();
        self.write(
            &format!("/{frame}/depth"),
            &RawImage {
                frame_id: frame.clone(),
                width: w,
                height: h,
                encoding: "32FC1".into(),
                step: 4 * w,
                data: depth.into(),
                ..Default::default()
            },
        )?;
        self.write(
            &format!("/{frame}/calibration"),
            &CameraCalibration {
                frame_id: frame.clone(),
                width: w,
                height: h,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: vec![k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0],
                r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: vec![k.fx_px, 0.0, k.cx_px, 0.0, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0],
                ..Default::default()
            },
        )?;
        let p = fg_pose(world_from_camera);
        self.write(
            "/tf",
            &FrameTransform {
                parent_frame_id: "world".into(),
                child_frame_id: frame.clone(),
                translation: p.position,
                rotation: p.orientation,
                ..Default::default()
            },
        )?;
        let update = |boxes: &[BoxMarker<'_>], color: Color| SceneUpdate {
            entities: boxes
                .iter()
                .map(|b| SceneEntity {
                    frame_id: frame.clone(),
                    id: b.id.clone(),
                    cubes: vec![CubePrimitive {
                        pose: Some(fg_pose(b.camera_from_object)),
                        size: Some(FgVector3 { x: b.size_m.x, y: b.size_m.y, z: b.size_m.z }),
                        color: Some(color),
                    }],
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        };
        self.write(
            &format!("/{frame}/boxes/ground_truth"),
            &update(truth, Color { r: 0.2, g: 0.9, b: 0.3, a: 0.4 }),
        )?;
        self.write(
            &format!("/{frame}/boxes/{predictor}"),
            &update(predicted, Color { r: 0.95, g: 0.2, b: 0.2, a: 0.4 }),
        )?;
        self.time_ns += 100_000_000;
        Ok(())
    }

    /// The log time of the next frame, ns.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Sets the log time of the next frame, ns (a sequence's frames at their timestamps).
    pub fn set_time_ns(&mut self, time_ns: u64) {
        self.time_ns = time_ns;
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map_err(err)?;
        Ok(())
    }
}

/// The recorder as a per-view sink of a run: each view's images, calibration, transform, and the
/// true boxes of the objects visible in it beside the predicted ones (on the predictor's channel).
/// Views follow each other 100 ms apart; the frames of a sequence are one camera's channels
/// (`/<scene>/<camera>/…`, the frame suffix dropped) at the sequence's timestamps, so a player
/// (Foxglove) plays the sequence at its rate.
pub struct RecordingSink {
    recorder: Recorder,
    predictor: String,
    /// Log time of the current sequence's first frame, ns.
    sequence_start_ns: u64,
}

impl RecordingSink {
    /// Records into `path`; `predictor` names the channel of the predicted boxes (characters other
    /// than ASCII letters, digits and `-` become `_`).
    pub fn create(path: &Path, predictor: &str) -> Result<Self, RecordError> {
        let predictor =
            predictor.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
        Ok(RecordingSink { recorder: Recorder::create(path)?, predictor, sequence_start_ns: 0 })
    }
}

impl crate::run::sink::ViewSink for RecordingSink {
    fn view(&mut self, f: &crate::run::sink::ViewFrame<'_>) -> Result<(), String> {
        let v = f.view;
        let truth: Vec<BoxMarker<'_>> = f
            .scene
            .objects
            .iter()
            .filter(|o| {
                v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0)
                    >= crate::run::observe::MIN_VISIB_FRACT
            })
            .filter_map(|o| {
                f.truth.get(&o.instance_id).map(|(p, s)| BoxMarker {
                    camera_from_object: p,
                    size_m: s,
                    id: format!("{}", o.instance_id),
                })
            })
            .collect();
        let predicted: Vec<BoxMarker<'_>> = f
            .predictions
            .iter()
            .map(|e| BoxMarker {
                camera_from_object: &e.camera_from_object,
                size_m: &e.size_m,
                id: format!("{}", e.instance_id),
            })
            .collect();
        let camera = match f.sequence {
            Some(s) => {
                if s.frame_index == 0 {
                    self.sequence_start_ns = self.recorder.time_ns();
                }
                self.recorder.set_time_ns(self.sequence_start_ns + (s.timestamp_s * 1e9).round() as u64);
                v.camera.name.rsplit_once('@').map_or(v.camera.name.as_str(), |(c, _)| c)
            }
            None => &v.camera.name,
        };
        self.recorder
            .frame(
                &f.scene.scene_id,
                camera,
                &v.camera.intrinsics,
                &v.camera.world_from_camera,
                &v.view.rgb_hxwx3,
                &f.observation.depth_hxw_m,
                &truth,
                &self.predictor,
                &predicted,
            )
            .map_err(|e| e.to_string())
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        Ok(self.recorder.finish()?)
    }
}
