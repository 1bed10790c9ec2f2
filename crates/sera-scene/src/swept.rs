//! Swept (continuous) collision checking of a straight joint-space segment.
//!
//! # Guarantee
//! Every arm moves along `q(t) = qa + t (qb - qa)`, `t ∈ [0, 1]`, all at once. For each
//! body the scene knows a bound `B` on how far any of its points can travel per unit `t`
//! (the lever-arm bound of [`sera_robot::RobotModel::displacement_bounds`], summed over the
//! DoF changes). Two bodies at distance `d` therefore cannot touch before `t + d / (B_a +
//! B_b)`; for two links of the same arm only the joints between them count, since the
//! joints they share move both rigidly. The check advances `t` by the smallest such step over all pairs (conservative
//! advancement), so:
//!
//! * [`SweptOutcome::Free`] means **every** configuration of the segment, not only the
//!   checked ones, has every selected pair at a distance > 0: no collision can be missed
//!   between checked states;
//! * [`SweptOutcome::Collision`] means some checked state had a pair closer than
//!   `tolerance_m` (default 0.1 mm): a real contact, or a near miss within the tolerance,
//!   reported on the safe side.
//!
//! The number of states grows as the segment gets closer to contact; far from obstacles
//! a handful suffice.

use serde::Serialize;

use crate::body::Owner;
use crate::query::QueryContext;
use crate::scene::{LinkRef, PairMask};

/// A pair whose separating-axis gap exceeds the contact distance by this much advances by
/// that gap instead of its exact distance (a smaller, still safe step, for far less work).
const AXIS_STEP_M: f64 = 0.01;

/// Settings of the swept check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweptSettings {
    /// Distance below which a state counts as contact (default 1e-4 m).
    pub tolerance_m: f64,
    /// Safety cap on checked states; reaching it reports a collision (default 100,000).
    pub max_states: usize,
    /// Clearance every configuration of the segment must keep (default 0): the check then
    /// advances only as far as no pair can come nearer than this, and a state nearer than
    /// `margin_m + tolerance_m` is reported. A margin turns "free" into "free by at
    /// least this much", as a planner that wants room to spare needs.
    pub margin_m: f64,
}

impl Default for SweptSettings {
    fn default() -> Self {
        Self {
            tolerance_m: 1e-4,
            max_states: 100_000,
            margin_m: 0.0,
        }
    }
}

/// Outcome of a swept check.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum SweptOutcome {
    /// The whole segment is collision-free.
    Free {
        /// States evaluated.
        states_checked: usize,
    },
    /// A state within `tolerance_m` of contact was found.
    Collision {
        /// Segment parameter of that state (0 = start, 1 = end).
        t: f64,
        /// The pair.
        a: LinkRef,
        /// The pair.
        b: LinkRef,
        /// States evaluated.
        states_checked: usize,
    },
}

impl SweptOutcome {
    /// `true` for [`SweptOutcome::Free`].
    pub fn is_free(&self) -> bool {
        matches!(self, SweptOutcome::Free { .. })
    }
}

impl QueryContext<'_> {
    /// Checks the straight joint-space segment from `qa` to `qb` (one DoF vector per arm
    /// at each end) against the pairs selected by `mask`. See the module docs for the
    /// guarantee.
    ///
    /// # Panics
    /// When vector counts or lengths do not match the scene.
    pub fn swept_check(
        &mut self,
        qa: &[&[f64]],
        qb: &[&[f64]],
        mask: PairMask,
        settings: &SweptSettings,
    ) -> SweptOutcome {
        let scene = self.scene;
        assert_eq!(qa.len(), scene.arms.len());
        assert_eq!(qb.len(), scene.arms.len());
        // Motion bound of a body per unit t, counting only the DoFs in `dofs`.
        let speed = |i: usize, dofs: u64| -> f64 {
            match scene.bodies[i].owner {
                Owner::Arm { arm, link } => scene.arms[arm].displacement_bounds[link.0]
                    .iter()
                    .zip(qa[arm].iter().zip(qb[arm]))
                    .enumerate()
                    .filter(|(d, _)| *d >= 64 || dofs & (1 << d) != 0)
                    .map(|(_, (r, (a, b)))| r * (b - a).abs())
                    .sum(),
                Owner::Static { .. } => 0.0,
            }
        };
        // Relative motion bound of every pair. Two links of one arm move rigidly together
        // under the joints they share, which cannot change their distance: only the joints
        // between them count.
        // (Each body's bound over all its DoFs once; pairs outside `mask` are never read.)
        let whole: Vec<f64> = (0..scene.bodies.len())
            .map(|i| speed(i, u64::MAX))
            .collect();
        let rel_speed: Vec<f64> = scene
            .pairs
            .iter()
            .map(|p| {
                let (ma, mb) = (scene.bodies[p.a].dof_mask, scene.bodies[p.b].dof_mask);
                if !mask.contains(p.kind) {
                    return 0.0;
                }
                match p.kind {
                    crate::scene::PairKind::SelfCollision => {
                        // A DoF moves both rigidly only when it drives the same joints in
                        // both chains (a mimic joint drives a second one: the fingers).
                        let (ba, bb) = (&scene.bodies[p.a], &scene.bodies[p.b]);
                        let masks = match ba.owner {
                            Owner::Arm { arm, .. } => scene.arms[arm].dof_joint_masks.as_slice(),
                            Owner::Static { .. } => &[],
                        };
                        let mut shared = 0u64;
                        for (d, &jm) in masks.iter().enumerate().take(64) {
                            let bit = 1u64 << d;
                            if ma & mb & bit != 0
                                && jm != u64::MAX
                                && ba.joint_mask & jm == bb.joint_mask & jm
                            {
                                shared |= bit;
                            }
                        }
                        speed(p.a, ma & !shared) + speed(p.b, mb & !shared)
                    }
                    _ => whole[p.a] + whole[p.b],
                }
            })
            .collect();
        let mut q: Vec<Vec<f64>> = qa.iter().map(|v| v.to_vec()).collect();
        let margin = settings.margin_m.max(0.0);
        let near = settings.tolerance_m + margin;
        let mut t = 0.0f64;
        let mut states = 0usize;
        loop {
            for (arm, v) in q.iter_mut().enumerate() {
                for (k, x) in v.iter_mut().enumerate() {
                    *x = qa[arm][k] + t * (qb[arm][k] - qa[arm][k]);
                }
            }
            // (One or two arms: no allocation per state.)
            match q.as_slice() {
                [a] => self.set_configuration(&[a]),
                [a, b] => self.set_configuration(&[a, b]),
                _ => {
                    let refs: Vec<&[f64]> = q.iter().map(|v| v.as_slice()).collect();
                    self.set_configuration(&refs);
                }
            }
            states += 1;
            let remaining = 1.0 - t;
            let mut step = f64::INFINITY;
            for (k, (p, &rel)) in scene.pairs.iter().zip(&rel_speed).enumerate() {
                if !mask.contains(p.kind) {
                    continue;
                }
                if rel == 0.0 && t > 0.0 {
                    continue; // this pair's distance cannot change along the segment
                }
                let (gap, dir) = self.lower_bound(k, p);
                if gap > near && gap - rel * remaining > margin {
                    continue; // the bounds cannot come within the margin before the end
                }
                // A separating axis far enough apart bounds the step without the exact
                // distance (any lower bound keeps the guarantee).
                let gap = gap.max(self.pair_axis_gap(k, p, dir));
                if gap > near + AXIS_STEP_M {
                    if rel > 0.0 {
                        step = step.min((gap - margin) / rel);
                    }
                    continue;
                }
                let d = self.pair_distance(p, dir);
                if d <= near {
                    return SweptOutcome::Collision {
                        t,
                        a: scene.owner_ref(scene.bodies[p.a].owner),
                        b: scene.owner_ref(scene.bodies[p.b].owner),
                        states_checked: states,
                    };
                }
                if rel > 0.0 {
                    step = step.min((d - margin) / rel);
                }
            }
            if step > remaining {
                return SweptOutcome::Free {
                    states_checked: states,
                };
            }
            if states >= settings.max_states {
                return SweptOutcome::Collision {
                    t,
                    a: LinkRef {
                        arm: None,
                        name: "max_states reached".into(),
                    },
                    b: LinkRef {
                        arm: None,
                        name: "max_states reached".into(),
                    },
                    states_checked: states,
                };
            }
            t += step;
        }
    }

    /// Two-arm form of [`QueryContext::swept_check`] over every pair kind.
    pub fn swept_free(&mut self, q1a: &[f64], q2a: &[f64], q1b: &[f64], q2b: &[f64]) -> bool {
        self.swept_check(
            &[q1a, q2a],
            &[q1b, q2b],
            PairMask::ALL,
            &SweptSettings::default(),
        )
        .is_free()
    }
}
