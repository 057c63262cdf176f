//! A suite's `[sequence]` table: each scene is settled once and seen by its main camera over a
//! sequence of frames while the camera moves (`docs/stability.md`).
//!
//! ```toml
//! [sequence]
//! frames = 20          # 2..=600
//! rate_hz = 15.0       # frame rate, (0, 240]
//! camera = "orbit"     # static | orbit | handheld
//! orbit_arc_deg = 30   # orbit only: the arc swept about the vertical through the look-at point
//! shake_mm = 4         # handheld only: RMS of the hand's translation (norm), mm
//! shake_deg = 1        # handheld only: RMS of the hand's rotation (angle), degrees
//! shake_hz = 1.5       # handheld only: the shake's middle frequency, Hz
//! ```
//!
//! A parameter of another motion is an error naming it. The motions are made in
//! `run::sequence::camera_path`.

use serde::{Deserialize, Serialize};

/// How the camera moves over a sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraMotion {
    /// The camera stands still: only the sensors' noise changes from frame to frame.
    Static,
    /// The camera turns about the vertical axis through its look-at point at constant speed,
    /// `orbit_arc_deg` over the sequence, centred on the scene's camera (a robot's wrist camera
    /// sweeping the workspace).
    Orbit,
    /// The camera is held by hand: a smooth shake of translation and rotation about the scene's
    /// camera pose (three sinusoids per degree of freedom near `shake_hz`, seeded phases).
    Handheld,
}

/// The `[sequence]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceConfig {
    /// Frames per scene.
    pub frames: u32,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Camera motion.
    pub camera: CameraMotion,
    /// Orbit: the arc swept over the sequence, degrees (default 30).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orbit_arc_deg: Option<f64>,
    /// Handheld: RMS translation of the shake, mm (default 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shake_mm: Option<f64>,
    /// Handheld: RMS rotation of the shake, degrees (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shake_deg: Option<f64>,
    /// Handheld: the shake's middle frequency, Hz (default 1.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shake_hz: Option<f64>,
}

impl SequenceConfig {
    /// The orbit's arc, degrees.
    pub fn orbit_arc_deg(&self) -> f64 {
        self.orbit_arc_deg.unwrap_or(30.0)
    }

    /// The shake's RMS translation, mm.
    pub fn shake_mm(&self) -> f64 {
        self.shake_mm.unwrap_or(4.0)
    }

    /// The shake's RMS rotation, degrees.
    pub fn shake_deg(&self) -> f64 {
        self.shake_deg.unwrap_or(1.0)
    }

    /// The shake's middle frequency, Hz.
    pub fn shake_hz(&self) -> f64 {
        self.shake_hz.unwrap_or(1.5)
    }

    /// Time of frame `k` since the first, s.
    pub fn timestamp_s(&self, k: u32) -> f64 {
        f64::from(k) / self.rate_hz
    }

    /// Checks the ranges, and that every parameter given belongs to the chosen motion: the key
    /// (`sequence.…`) and the problem.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let key = |k: &str| format!("sequence.{k}");
        if !(2..=600).contains(&self.frames) {
            return Err((key("frames"), format!("{} is out of range 2..=600", self.frames)));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 240.0) {
            return Err((key("rate_hz"), format!("{} is out of range (0, 240]", self.rate_hz)));
        }
        let params = [
            ("orbit_arc_deg", self.orbit_arc_deg, CameraMotion::Orbit, 0.0..=360.0),
            ("shake_mm", self.shake_mm, CameraMotion::Handheld, 0.0..=100.0),
            ("shake_deg", self.shake_deg, CameraMotion::Handheld, 0.0..=20.0),
            ("shake_hz", self.shake_hz, CameraMotion::Handheld, 0.01..=30.0),
        ];
        for (name, value, motion, range) in params {
            let Some(v) = value else { continue };
            if motion != self.camera {
                return Err((
                    key(name),
                    format!(
                        "applies to camera = {:?}, and this sequence's camera is {:?}",
                        motion, self.camera
                    )
                    .to_lowercase(),
                ));
            }
            if !range.contains(&v) {
                return Err((key(name), format!("{v} is out of range {}..={}", range.start(), range.end())));
            }
        }
        Ok(())
    }

    /// One line for reports: `20 frames at 15 Hz, orbit 30°`.
    pub fn describe(&self) -> String {
        let motion = match self.camera {
            CameraMotion::Static => "static camera".to_owned(),
            CameraMotion::Orbit => format!("orbit {}°", self.orbit_arc_deg()),
            CameraMotion::Handheld => {
                format!("handheld {} mm / {}° at {} Hz", self.shake_mm(), self.shake_deg(), self.shake_hz())
            }
        };
        format!("{} frames at {} Hz, {motion}", self.frames, self.rate_hz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(text: &str) -> Result<SequenceConfig, String> {
        let c: SequenceConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        c.validate().map_err(|(k, p)| format!("{k}: {p}"))?;
        Ok(c)
    }

    #[test]
    fn parameters_belong_to_their_motion() {
        let ok = seq("frames = 10\nrate_hz = 15\ncamera = 'orbit'\norbit_arc_deg = 20").unwrap();
        assert_eq!(ok.describe(), "10 frames at 15 Hz, orbit 20°");
        let wrong = seq("frames = 10\nrate_hz = 15\ncamera = 'static'\nshake_mm = 3").unwrap_err();
        assert!(wrong.contains("sequence.shake_mm") && wrong.contains("handheld"), "{wrong}");
        let range = seq("frames = 1\nrate_hz = 15\ncamera = 'static'").unwrap_err();
        assert!(range.contains("sequence.frames: 1 is out of range"), "{range}");
        let rate = seq("frames = 5\nrate_hz = 0\ncamera = 'static'").unwrap_err();
        assert!(rate.contains("sequence.rate_hz"), "{rate}");
        let motion = seq("frames = 5\nrate_hz = 5\ncamera = 'dolly'").unwrap_err();
        assert!(motion.contains("dolly"), "{motion}");
    }
}
