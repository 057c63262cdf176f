//! Pinhole camera intrinsics in the OpenCV convention.

use nalgebra::{Point2, Point3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, OpenCV convention: x right, y down, z forward; pixel centres at integer
/// coordinates; `u = fx·x/z + cx`, `v = fy·y/z + cy`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraIntrinsics {
    /// Image width in pixels.
    pub width_px: u32,
    /// Image height in pixels.
    pub height_px: u32,
    /// Focal length along x, in pixels.
    pub fx_px: f64,
    /// Focal length along y, in pixels.
    pub fy_px: f64,
    /// Principal point x, in pixels.
    pub cx_px: f64,
    /// Principal point y, in pixels.
    pub cy_px: f64,
}

impl CameraIntrinsics {
    /// Projects a point in the camera frame to pixel coordinates; `None` behind the camera.
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        (point_in_camera.z > 0.0).then(|| {
            Point2::new(
                self.fx_px * point_in_camera.x / point_in_camera.z + self.cx_px,
                self.fy_px * point_in_camera.y / point_in_camera.z + self.cy_px,
            )
        })
    }

    /// Back-projects pixel `(u, v)` with z-depth `depth_m` (not ray length) to the camera frame.
    pub fn backproject(&self, u_px: f64, v_px: f64, depth_m: f64) -> Point3<f64> {
        Point3::new(
            (u_px - self.cx_px) / self.fx_px * depth_m,
            (v_px - self.cy_px) / self.fy_px * depth_m,
            depth_m,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_backproject() {
        let k = CameraIntrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 600.0,
            fy_px: 601.0,
            cx_px: 319.5,
            cy_px: 239.5,
        };
        let p = k.backproject(100.25, 400.0, 1.3);
        assert!((p.z - 1.3).abs() < 1e-15, "z-depth, not ray length");
        let uv = k.project(&p).unwrap();
        assert!((uv.x - 100.25).abs() < 1e-12 && (uv.y - 400.0).abs() < 1e-12);
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }
}
