//! Oriented-box (cuboid–cuboid) tests for the hot path.
//!
//! Why our own: in `in_collision` most time went to parry's generic SAT (support-point
//! queries per axis, 47% of the profile). The classic 15-axis separating-axis test on the
//! relative rotation matrix does the same job with ~100 flops and early exits; its answer
//! is checked against parry's `intersection_test_cuboid_cuboid` in the tests.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Rotation matrix and translation of box B in box A's frame.
#[inline]
fn relative(pos_a: &Isometry3<f64>, pos_b: &Isometry3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
    let ra = pos_a.rotation.to_rotation_matrix().into_inner();
    let rb = pos_b.rotation.to_rotation_matrix().into_inner();
    let r = ra.transpose() * rb;
    let t = ra.transpose() * (pos_b.translation.vector - pos_a.translation.vector);
    (r, t)
}

/// `true` when the boxes (half extents `ha`, `hb`, world poses `pos_a`, `pos_b`) touch or
/// overlap.
#[inline]
pub fn cuboids_overlap(
    pos_a: &Isometry3<f64>,
    ha: &Vector3<f64>,
    pos_b: &Isometry3<f64>,
    hb: &Vector3<f64>,
) -> bool {
    let (r, t) = relative(pos_a, pos_b);
    // |R| with a small epsilon so that nearly parallel edges do not produce a null axis.
    let abs = r.map(|x| x.abs() + 1e-12);
    for i in 0..3 {
        let rb = abs[(i, 0)] * hb.x + abs[(i, 1)] * hb.y + abs[(i, 2)] * hb.z;
        if t[i].abs() > ha[i] + rb {
            return false;
        }
    }
    for j in 0..3 {
        let ra = abs[(0, j)] * ha.x + abs[(1, j)] * ha.y + abs[(2, j)] * ha.z;
        let tb = r[(0, j)] * t.x + r[(1, j)] * t.y + r[(2, j)] * t.z;
        if tb.abs() > ra + hb[j] {
            return false;
        }
    }
    // Edge–edge axes A_i x B_j.
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let ra = ha[i1] * abs[(i2, j)] + ha[i2] * abs[(i1, j)];
            let rb = hb[j1] * abs[(i, j2)] + hb[j2] * abs[(i, j1)];
            let dist = (t[i2] * r[(i1, j)] - t[i1] * r[(i2, j)]).abs();
            if dist > ra + rb {
                return false;
            }
        }
    }
    true
}

/// The largest gap along a face normal of either box: a lower bound on their distance
/// (negative when no face axis separates them).
#[inline]
pub fn cuboids_face_gap(
    pos_a: &Isometry3<f64>,
    ha: &Vector3<f64>,
    pos_b: &Isometry3<f64>,
    hb: &Vector3<f64>,
) -> f64 {
    let (r, t) = relative(pos_a, pos_b);
    let mut gap = f64::NEG_INFINITY;
    for i in 0..3 {
        let rb = r[(i, 0)].abs() * hb.x + r[(i, 1)].abs() * hb.y + r[(i, 2)].abs() * hb.z;
        gap = gap.max(t[i].abs() - ha[i] - rb);
        let ra = r[(0, i)].abs() * ha.x + r[(1, i)].abs() * ha.y + r[(2, i)].abs() * ha.z;
        let tb = r[(0, i)] * t.x + r[(1, i)] * t.y + r[(2, i)] * t.z;
        gap = gap.max(tb.abs() - hb[i] - ra);
    }
    gap
}
