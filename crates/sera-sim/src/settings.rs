//! What every sensed method shares and what SERA's controller adds: [`SeraSettings`] (the
//! separation model after ISO/TS 15066 — speeds, accelerations, margins, the obstacle
//! memory — and SERA's own knobs) and [`Features`], sera's changes to the paper's
//! controller, each one flag.

use sera_graph::Repair;
use sera_sensors::UltrasonicModel;
use serde::{Deserialize, Serialize};

/// Parameters of SERA's controller; `Default` = sera's values, [`SeraSettings::paper`] =
/// the paper's controller (method `sera-paper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeraSettings {
    /// sera's improvements over the paper's controller (each can be turned off alone).
    pub features: Features,
    /// Approach speed `v_h` assumed for a point before its sensor has a rate (m/s).
    pub other_speed_m_s: f64,
    /// arm_2's joint speed limit (rad/s).
    pub joint_speed: f64,
    /// Joint acceleration limit (rad/s²), for the stopping time.
    pub joint_accel: f64,
    /// Control step (s).
    pub control_dt_s: f64,
    /// How long an obstacle point is remembered (s) without `features.memory`; with it,
    /// how long a point's approach speed `v_h` keeps growing its radius.
    pub memory_s: f64,
    /// With `features.memory`: how long a point no sensor sees past is remembered (s).
    pub memory_max_s: f64,
    /// `C`: extra separation (m).
    pub margin_m: f64,
    /// Extra room a path should keep beyond `S` (m): nodes inside it cost
    /// `prefer_penalty_rad` more.
    pub prefer_m: f64,
    /// The cost of a node with less than `prefer_m` of room to spare (rad of joint travel).
    pub prefer_penalty_rad: f64,
    /// Ignore all sensors (the blind ablation).
    pub blind: bool,
    /// Read arm_1's true link boxes instead of the sensors (the oracle upper bound).
    pub oracle: bool,
    /// How a blocked path is repaired: the local bridge's budget and the heuristic weight
    /// of both repair searches (see [`sera_graph::Repair`]).
    pub repair: Repair,
    /// Expansions a reactive search (repair, retry, refinement) may spend in one control
    /// cycle. A search that runs out holds the arm (as when no path exists) and the next
    /// retry gets twice the budget, unbounded from 64× on; success resets it. This keeps a
    /// control cycle near 1 ms while no path exists, instead of exhausting the roadmap every
    /// sensor period.
    pub search_budget: usize,
    /// With `features.anytime`: the expansions a plan's search may spend per control cycle.
    pub cycle_expansions: usize,
    /// With `features.wait`: the shortest wait worth holding for (s).
    pub wait_min_s: f64,
    /// With `features.wait`: the wait as a share of the time the detour adds.
    pub wait_factor: f64,
    /// With `features.unseen`: how far from a sensed point an unseen part of arm_1 may be
    /// (m): the extent of a link attached there.
    pub unseen_m: f64,
    /// Move away when stopped and approached.
    pub evade: bool,
    /// Joint-space radius searched for an evasive node (rad).
    pub evade_radius_rad: f64,
    /// Smallest approach speed that makes the arm evade (m/s); the range-rate estimate of
    /// a standing obstacle stays below it.
    pub evade_min_speed_m_s: f64,
}

/// sera's changes to the paper's controller, one flag each so that each can be ablated
/// alone. `memory` and `unseen` are perception and `directional` the separation governor,
/// shared with the baselines (which use [`crate::perception::Perception`] too); the others are the roadmap
/// controller's.
/// `Default` = what sera runs: the flags that measured better than the paper's controller
/// on the tuning seeds (see the README's ablation table); the others are kept, off, for
/// the ablation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Features {
    /// Memory that matches what is there: a standing point (approach speed ≤
    /// [`crate::perception::STANDING_M_S`]) seen from near (≤
    /// [`crate::perception::PERSIST_RANGE_M`]) stays until a sensor sees past it
    /// (free-space evidence) or for `memory_max_s`, not `memory_s`; the same place seen
    /// again refreshes it instead of adding a point.
    pub memory: bool,
    /// Paths that go straight: each control cycle the arm tries to skip the next node (every
    /// tenth cycle the goal itself) by a straight motion that keeps `prefer_m` of room from
    /// the remembered points (checked again whenever the memory changes). Off: it drives
    /// arm_2's wrist into arm_1's unseen wrist (see the README).
    pub straight: bool,
    /// Separation with directed speeds along the braking motion
    /// ([`crate::perception::Perception::govern`]). Off: faster near arm_1, it meets the parts no sensor saw.
    pub directional: bool,
    /// Held by the governor with nothing approaching for two sensor periods, back off to
    /// the evasive node and plan on from there (else the arm may wait where an edge passes
    /// nearer than its nodes). Off: it loses more than it frees.
    pub back_off: bool,
    /// Every control cycle bounded: a plan's search runs at most
    /// [`SeraSettings::cycle_expansions`] expansions per cycle and goes on in the next
    /// (the arm holds meanwhile), instead of a retry budget that doubles until a search
    /// takes as long as it needs.
    pub anytime: bool,
    /// Waiting is a move: when a threat blocks the path ahead and the detour adds more than
    /// [`SeraSettings::wait_min_s`] of travel, hold where the arm is for that extra time ×
    /// [`SeraSettings::wait_factor`] (a ski-rental rule) and go on along the path if the way
    /// clears, else take the way there is then (and no new wait for as long again). Off: near
    /// a parked arm_1 the wait ends with the arm so close that the radii capped at its own
    /// distance call the blocked path free, and the governor holds it there (see the README).
    pub wait: bool,
    /// Parts no sensor has seen: every standing remembered point stands for what a link of
    /// arm_1 attached there can occupy, a ball of [`SeraSettings::unseen_m`] — the radius is kept
    /// by paths and the governor alike (capped, like every radius, at the arm's own distance
    /// so that it can always move away), for standing points (a parked arm_1). Off: even
    /// 3 cm costs 3 (A) and 12 (B) points of SR on the tuning seeds and does not stop the
    /// wrist contacts, whose nearest sensed point is farther (see the README).
    pub unseen: bool,
}

impl Default for Features {
    fn default() -> Self {
        Self::SERA
    }
}

impl Features {
    /// What sera runs.
    pub const SERA: Features = Features {
        memory: true,
        straight: false,
        directional: false,
        back_off: false,
        anytime: true,
        wait: false,
        unseen: false,
    };
    /// None (the paper's controller).
    pub const NONE: Features = Features {
        memory: false,
        straight: false,
        directional: false,
        back_off: false,
        anytime: false,
        wait: false,
        unseen: false,
    };
    /// The flags' names, in order (for `--without` and `--with`).
    pub const NAMES: [&'static str; 7] = [
        "memory",
        "straight",
        "directional",
        "back-off",
        "anytime",
        "wait",
        "unseen",
    ];

    /// The flag called `name`, if one is.
    pub fn flag(&mut self, name: &str) -> Option<&mut bool> {
        Some(match name {
            "memory" => &mut self.memory,
            "straight" => &mut self.straight,
            "directional" => &mut self.directional,
            "back-off" => &mut self.back_off,
            "anytime" => &mut self.anytime,
            "wait" => &mut self.wait,
            "unseen" => &mut self.unseen,
            _ => return None,
        })
    }
}

impl Default for SeraSettings {
    fn default() -> Self {
        Self {
            features: Features::SERA,
            memory_max_s: 10.0,
            other_speed_m_s: 0.25,
            joint_speed: 1.0,
            joint_accel: 2.0,
            control_dt_s: 0.005,
            memory_s: 0.3,
            margin_m: 0.02,
            prefer_m: 0.08,
            prefer_penalty_rad: 0.5,
            blind: false,
            oracle: false,
            repair: Repair::default(),
            search_budget: 300,
            cycle_expansions: 1000,
            wait_min_s: 0.2,
            wait_factor: 0.5,
            unseen_m: 0.03,
            evade: true,
            evade_radius_rad: 0.8,
            evade_min_speed_m_s: 0.15,
        }
    }
}

impl SeraSettings {
    /// The paper's controller (method `sera-paper`): no [`Features`].
    pub fn paper() -> Self {
        Self {
            features: Features::NONE,
            ..Self::default()
        }
    }

    /// Reaction time `T_r` (s).
    pub fn reaction_s(&self, model: &UltrasonicModel) -> f64 {
        model.period_s + self.control_dt_s
    }

    /// Stopping time `T_s` (s) from point speed `v_r` when the arm's fastest point moves
    /// `k` m/s per rad/s of its fastest joint: `(v_r / k) / joint_accel`.
    pub fn stopping_s(&self, v_r: f64, k: f64) -> f64 {
        if k <= 0.0 {
            0.0
        } else {
            v_r / k / self.joint_accel
        }
    }

    /// `Z_d` of a point seen at range `r` (m).
    pub fn uncertainty(&self, model: &UltrasonicModel, r: f64) -> f64 {
        3.0 * model.noise_sigma_m + r * model.half_angle_rad().tan()
    }

    /// The safety distance `S` for a point seen at range `r` approaching at `v_h`, with
    /// arm_2's largest point speed `v_r` (`k` m/s per rad/s, see [`Self::stopping_s`]).
    ///
    /// ```
    /// use sera_sim::SeraSettings;
    /// let (s, model) = (SeraSettings::default(), sera_sensors::UltrasonicModel::default());
    /// // arm_2 standing still, a point 0.3 m away closing in at 0.25 m/s:
    /// // S = v_h·T_r + Z_d + C with T_r = 50 ms + 5 ms.
    /// let t_r = model.period_s + s.control_dt_s;
    /// let z_d = 3.0 * model.noise_sigma_m + 0.3 * model.half_angle_rad().tan();
    /// let expected = 0.25 * t_r + z_d + s.margin_m;
    /// assert!((s.safety_distance(&model, 0.0, 1.0, 0.3, 0.25) - expected).abs() < 1e-12);
    /// // The speed it allows at distance d gives S = d exactly.
    /// let v = s.allowed_speed(&model, 0.2, 0.8, 0.3, 0.25);
    /// assert!((s.safety_distance(&model, v, 0.8, 0.3, 0.25) - 0.2).abs() < 1e-9);
    /// ```
    pub fn safety_distance(
        &self,
        model: &UltrasonicModel,
        v_r: f64,
        k: f64,
        r: f64,
        v_h: f64,
    ) -> f64 {
        let (t_r, t_s) = (self.reaction_s(model), self.stopping_s(v_r, k));
        v_h * (t_r + t_s) + v_r * t_r + v_r * t_s / 2.0 + self.uncertainty(model, r) + self.margin_m
    }

    /// The largest `v_r` with `S(v_r) ≤ d` for a point (range `r`, approach `v_h`): the
    /// positive root of the quadratic `S(v_r) = d` (`T_s` grows with `v_r`); negative when
    /// even a standing arm is too close.
    pub fn allowed_speed(&self, model: &UltrasonicModel, d: f64, k: f64, r: f64, v_h: f64) -> f64 {
        let c = self.safety_distance(model, 0.0, k, r, v_h) - d;
        if c > 0.0 {
            return -c;
        }
        let t_r = self.reaction_s(model);
        if k <= 0.0 {
            return f64::INFINITY;
        }
        let a = 1.0 / (2.0 * k * self.joint_accel);
        let b = v_h / (k * self.joint_accel) + t_r;
        (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
    }
}
