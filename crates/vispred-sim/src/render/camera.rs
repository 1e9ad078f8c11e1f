//! The perspective camera, placed as PyBullet's `computeViewMatrixFromYawPitchRoll` places it
//! (z up) with `computeProjectionMatrixFOV`'s vertical field of view.

use glam::{DVec3, Vec3};

/// The reference's projection parameters.
pub const FOV_Y_DEG: f64 = 60.0;
pub const NEAR: f64 = 0.1;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    /// Unit axes of the view: image-right, image-up, and the viewing direction.
    right: DVec3,
    up: DVec3,
    forward: DVec3,
    pub width: u32,
    pub height: u32,
    /// 1 / tan(fov_y / 2).
    focal: f64,
}

impl Camera {
    /// Bullet's convention: the eye sits `distance` from `target` after rotating (0, −d, 0) by
    /// pitch about x and then yaw about z; the up vector is world z.
    pub fn bullet(target: Vec3, distance: f64, yaw_deg: f64, pitch_deg: f64, width: u32, height: u32) -> Self {
        let (yaw, pitch) = (yaw_deg.to_radians(), pitch_deg.to_radians());
        let target = target.as_dvec3();
        let offset = DVec3::new(
            distance * pitch.cos() * yaw.sin(),
            -distance * pitch.cos() * yaw.cos(),
            -distance * pitch.sin(),
        );
        Camera::look_at(target + offset, target, width, height)
    }

    pub fn look_at(eye: DVec3, target: DVec3, width: u32, height: u32) -> Self {
        let forward = (target - eye).normalize();
        let right = forward.cross(DVec3::Z).normalize();
        let up = right.cross(forward);
        let focal = 1.0 / (FOV_Y_DEG.to_radians() / 2.0).tan();
        Camera { eye, right, up, forward, width, height, focal }
    }

    /// World point to view coordinates: (right, up, depth along the viewing direction).
    pub fn to_view(&self, p: Vec3) -> DVec3 {
        let d = p.as_dvec3() - self.eye;
        DVec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }

    /// View point (depth > 0) to continuous pixel coordinates, rows growing downwards.
    pub fn view_to_pixel(&self, v: DVec3) -> (f64, f64) {
        let aspect = f64::from(self.width) / f64::from(self.height);
        let ndc_x = v.x * self.focal / aspect / v.z;
        let ndc_y = v.y * self.focal / v.z;
        ((ndc_x + 1.0) * 0.5 * f64::from(self.width), (1.0 - ndc_y) * 0.5 * f64::from(self.height))
    }

    /// The pixel a world point projects to, if it is in front of the camera.
    pub fn project(&self, p: Vec3) -> Option<(f64, f64)> {
        let v = self.to_view(p);
        (v.z > NEAR).then(|| self.view_to_pixel(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eye_positions_match_the_spec() {
        let c = Camera::bullet(Vec3::new(1.65, 0.75, 0.42), 0.8, 90.0, -24.0, 800, 900);
        assert!((c.eye - DVec3::new(2.381, 0.75, 0.745)).length() < 2e-3, "{:?}", c.eye);
        let c = Camera::bullet(Vec3::new(0.75, 1.25, 0.42), 1.3, 70.0, -38.0, 1200, 900);
        assert!((c.eye - DVec3::new(1.713, 0.900, 1.220)).length() < 2e-3, "{:?}", c.eye);
    }

    #[test]
    fn world_y_is_image_right_and_z_is_image_up() {
        let c = Camera::bullet(Vec3::new(1.65, 0.75, 0.42), 0.8, 90.0, -24.0, 800, 900);
        let (cx, cy) = c.project(Vec3::new(1.65, 0.75, 0.42)).unwrap();
        assert!((cx - 400.0).abs() < 1e-6 && (cy - 450.0).abs() < 1e-6);
        let (rx, _) = c.project(Vec3::new(1.65, 0.85, 0.42)).unwrap();
        let (_, uy) = c.project(Vec3::new(1.65, 0.75, 0.52)).unwrap();
        assert!(rx > cx && uy < cy);
    }
}
