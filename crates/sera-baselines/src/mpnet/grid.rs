//! What the obstacle encoder reads: the sensed points as an occupancy grid.
//!
//! MPNet encodes an obstacle point cloud of fixed size. arm_2 senses a varying handful of
//! points, so they are binned into a fixed voxel grid over the shared workspace first (1 for
//! a cell holding at least one point, 0 otherwise); the encoder network maps the grid to a
//! short code. Points outside the grid are left out (they are far from both arms).

use serde::{Deserialize, Serialize};

/// A voxel grid over an axis-aligned box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleGrid {
    /// Lower corner (world, m).
    pub lo: [f64; 3],
    /// Upper corner (world, m).
    pub hi: [f64; 3],
    /// Cells along x, y, z.
    pub dims: [usize; 3],
}

impl ObstacleGrid {
    /// The grid over the scene's static boxes (the table) in x and y, from their top up to
    /// `height` m above it, with `dims` cells. Without statics: a 2 m cube at the origin.
    pub fn over_statics(scene: &sera_scene::Scene, height: f64, dims: [usize; 3]) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for s in &scene.statics {
            // The box's corners (it may be rotated).
            let h = s.size / 2.0;
            for c in 0..8 {
                let local = corner(&h, c);
                let w = s.world_from_box * local;
                for k in 0..3 {
                    lo[k] = lo[k].min(w[k]);
                    hi[k] = hi[k].max(w[k]);
                }
            }
        }
        if !lo[0].is_finite() {
            return Self {
                lo: [-1.0, -1.0, 0.0],
                hi: [1.0, 1.0, 2.0],
                dims,
            };
        }
        let top = hi[2];
        Self {
            lo: [lo[0], lo[1], top],
            hi: [hi[0], hi[1], top + height],
            dims,
        }
    }

    /// Number of cells (the encoder's input width).
    pub fn cells(&self) -> usize {
        self.dims.iter().product()
    }

    /// The cell of `p`, if inside.
    pub fn cell(&self, p: &[f64; 3]) -> Option<usize> {
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let span = self.hi[k] - self.lo[k];
            if span <= 0.0 || self.dims[k] == 0 {
                return None;
            }
            let f = (p[k] - self.lo[k]) / span;
            if !(0.0..1.0).contains(&f) {
                return None;
            }
            idx[k] = ((f * self.dims[k] as f64) as usize).min(self.dims[k] - 1);
        }
        Some((idx[2] * self.dims[1] + idx[1]) * self.dims[0] + idx[0])
    }

    /// Writes the occupancy of `points` into `out` (`cells()` values, 0 or 1).
    pub fn encode_into(&self, points: &[[f64; 3]], out: &mut [f32]) {
        out.fill(0.0);
        for p in points {
            if let Some(c) = self.cell(p) {
                out[c] = 1.0;
            }
        }
    }

    /// The occupancy of `points`.
    pub fn encode(&self, points: &[[f64; 3]]) -> Vec<f32> {
        let mut out = vec![0.0; self.cells()];
        self.encode_into(points, &mut out);
        out
    }
}

/// Corner `i` (bits: x, y, z sign) of a box with half extents `h`.
fn corner(h: &nalgebra::Vector3<f64>, i: usize) -> nalgebra::Point3<f64> {
    let sign = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
    nalgebra::Point3::new(sign(0) * h.x, sign(1) * h.y, sign(2) * h.z)
}

#[cfg(test)]
mod tests {
    use super::ObstacleGrid;

    #[test]
    fn points_land_in_their_cells() {
        let g = ObstacleGrid {
            lo: [0.0, 0.0, 0.0],
            hi: [1.0, 2.0, 3.0],
            dims: [2, 2, 3],
        };
        assert_eq!(g.cells(), 12);
        assert_eq!(g.cell(&[0.1, 0.1, 0.1]), Some(0));
        assert_eq!(g.cell(&[0.9, 0.1, 0.1]), Some(1));
        assert_eq!(g.cell(&[0.1, 1.9, 0.1]), Some(2));
        assert_eq!(g.cell(&[0.9, 1.9, 2.9]), Some(11));
        assert_eq!(g.cell(&[1.0, 0.5, 0.5]), None);
        assert_eq!(g.cell(&[-0.01, 0.5, 0.5]), None);
        let code = g.encode(&[[0.9, 1.9, 2.9], [0.95, 1.95, 2.95], [5.0, 0.0, 0.0]]);
        assert_eq!(code.iter().sum::<f32>(), 1.0);
        assert_eq!(code[11], 1.0);
    }

    #[test]
    fn the_default_scene_grid_covers_the_table() {
        let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
        let g = ObstacleGrid::over_statics(&scene, 1.0, [8, 6, 5]);
        assert!((g.lo[0] + 0.35).abs() < 1e-9 && (g.hi[0] - 1.05).abs() < 1e-9);
        assert!((g.lo[1] + 0.5).abs() < 1e-9 && (g.hi[1] - 0.5).abs() < 1e-9);
        assert!(g.lo[2].abs() < 1e-9 && (g.hi[2] - 1.0).abs() < 1e-9);
        assert_eq!(g.cells(), 240);
    }
}
