//! Triangle meshes of the body shapes, in world coordinates, with outward face normals.

use std::f32::consts::TAU;

use glam::Vec3;

use super::{Body, Shape};

/// One triangle and its outward unit normal (flat shading uses one normal per face).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub v: [Vec3; 3],
    pub n: Vec3,
}

const CYLINDER_SEGMENTS: usize = 40;
const SPHERE_SLICES: usize = 28;
const SPHERE_STACKS: usize = 14;

/// The body's surface as world-space triangles.
pub fn tessellate(body: &Body) -> Vec<Triangle> {
    let local = match body.shape {
        Shape::Cuboid { half } => cuboid(half),
        Shape::Cylinder { radius, half_height, open_top } => cylinder(radius, half_height, open_top),
        Shape::Sphere { radius } => sphere(radius),
    };
    local
        .into_iter()
        .map(|t| Triangle { v: t.v.map(|p| body.pose.apply(p)), n: (body.pose.rot * t.n).normalize_or_zero() })
        .collect()
}

/// A quad `a b c d` (counter-clockwise seen from outside) as two triangles.
fn quad(out: &mut Vec<Triangle>, a: Vec3, b: Vec3, c: Vec3, d: Vec3, n: Vec3) {
    out.push(Triangle { v: [a, b, c], n });
    out.push(Triangle { v: [a, c, d], n });
}

fn cuboid(h: Vec3) -> Vec<Triangle> {
    let mut out = Vec::with_capacity(12);
    let p = |x: f32, y: f32, z: f32| Vec3::new(x * h.x, y * h.y, z * h.z);
    // +x, -x, +y, -y, +z, -z faces.
    quad(&mut out, p(1., -1., -1.), p(1., 1., -1.), p(1., 1., 1.), p(1., -1., 1.), Vec3::X);
    quad(&mut out, p(-1., 1., -1.), p(-1., -1., -1.), p(-1., -1., 1.), p(-1., 1., 1.), -Vec3::X);
    quad(&mut out, p(1., 1., -1.), p(-1., 1., -1.), p(-1., 1., 1.), p(1., 1., 1.), Vec3::Y);
    quad(&mut out, p(-1., -1., -1.), p(1., -1., -1.), p(1., -1., 1.), p(-1., -1., 1.), -Vec3::Y);
    quad(&mut out, p(-1., -1., 1.), p(1., -1., 1.), p(1., 1., 1.), p(-1., 1., 1.), Vec3::Z);
    quad(&mut out, p(-1., 1., -1.), p(1., 1., -1.), p(1., -1., -1.), p(-1., -1., -1.), -Vec3::Z);
    out
}

fn cylinder(r: f32, hh: f32, open_top: bool) -> Vec<Triangle> {
    let n = CYLINDER_SEGMENTS;
    let mut out = Vec::with_capacity(n * 4);
    let rim = |i: usize| {
        let a = TAU * i as f32 / n as f32;
        Vec3::new(r * a.cos(), r * a.sin(), 0.0)
    };
    let top = Vec3::Z * hh;
    let bottom = -Vec3::Z * hh;
    for i in 0..n {
        let (p, q) = (rim(i), rim(i + 1));
        let mid = TAU * (i as f32 + 0.5) / n as f32;
        let side_n = Vec3::new(mid.cos(), mid.sin(), 0.0);
        quad(&mut out, p + bottom, q + bottom, q + top, p + top, side_n);
        if !open_top {
            out.push(Triangle { v: [top, p + top, q + top], n: Vec3::Z });
        }
        out.push(Triangle { v: [bottom, q + bottom, p + bottom], n: -Vec3::Z });
    }
    out
}

fn sphere(r: f32) -> Vec<Triangle> {
    let (ns, nt) = (SPHERE_SLICES, SPHERE_STACKS);
    let point = |i: usize, j: usize| {
        let phi = TAU * i as f32 / ns as f32;
        let theta = std::f32::consts::PI * j as f32 / nt as f32;
        Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * r
    };
    let mut out = Vec::with_capacity(ns * nt * 2);
    for j in 0..nt {
        for i in 0..ns {
            let (a, b, c, d) = (point(i, j), point(i, j + 1), point(i + 1, j + 1), point(i + 1, j));
            let n = ((a + b + c + d) / 4.0).normalize_or_zero();
            if j > 0 {
                out.push(Triangle { v: [a, b, d], n });
            }
            if j + 1 < nt {
                out.push(Triangle { v: [b, c, d], n });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Pose;

    fn outward(tris: &[Triangle]) -> bool {
        tris.iter().all(|t| {
            let c = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
            let geometric = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]);
            // Faces wind counter-clockwise seen from outside, and normals point away from the centre.
            geometric.dot(t.n) > 0.0 && c.dot(t.n) > 0.0
        })
    }

    #[test]
    fn closed_shapes_face_outwards() {
        let b = |shape| Body { shape, pose: Pose::at(Vec3::ZERO), rgba: [1.0; 4], owner: None };
        assert!(outward(&tessellate(&b(Shape::Cuboid { half: Vec3::new(0.1, 0.2, 0.3) }))));
        assert!(outward(&tessellate(&b(Shape::Cylinder { radius: 0.1, half_height: 0.2, open_top: false }))));
        assert!(outward(&tessellate(&b(Shape::Sphere { radius: 0.1 }))));
        assert_eq!(tessellate(&b(Shape::Cuboid { half: Vec3::ONE })).len(), 12);
    }
}
