//! The separation model every sensed method shares: speed and separation monitoring after
//! ISO/TS 15066 — the protective separation distance `S`, the speed it allows, and the
//! obstacle memory that feeds it. SERA, DRRT\* and MPNet all see arm_1 through
//! [`crate::perception::Perception`], which reads these settings; what only SERA's roadmap
//! controller uses is in [`crate::settings::SeraSettings`].

use sera_sensors::RangeSensor;

/// The separation model: arm_2's limits, the other arm's assumed speed, the margin, how
/// long obstacle points are remembered and the perception flags. `Default` = what sera
/// runs; [`Separation::paper`] = the paper's (no flag).
#[derive(Debug, Clone, PartialEq)]
pub struct Separation {
    /// Approach speed `v_h` assumed for a point before its sensor has a rate (m/s).
    pub other_speed_m_s: f64,
    /// arm_2's joint speed limit (rad/s).
    pub joint_speed: f64,
    /// Joint acceleration limit (rad/s²), for the stopping time.
    pub joint_accel: f64,
    /// Control step (s).
    pub control_dt_s: f64,
    /// How long an obstacle point is remembered (s) without `memory`; with it, how long a
    /// point's approach speed `v_h` keeps growing its radius.
    pub memory_s: f64,
    /// With `memory`: how long a point no sensor sees past is remembered (s).
    pub memory_max_s: f64,
    /// `C`: extra separation (m).
    pub margin_m: f64,
    /// With `unseen`: how far from a sensed point an unseen part of arm_1 may be (m): the
    /// extent of a link attached there.
    pub unseen_m: f64,
    /// Smallest approach speed the governor reports as an approach
    /// ([`crate::perception::Governed::approached`]; SERA evades from it); the range-rate
    /// estimate of a standing obstacle stays below it (m/s).
    pub evade_min_speed_m_s: f64,
    /// Ignore all sensors (the blind ablation).
    pub blind: bool,
    /// Memory that matches what is there: a standing point (approach speed ≤
    /// [`crate::perception::STANDING_M_S`]) seen from near (≤
    /// [`crate::perception::PERSIST_RANGE_M`]) stays until a sensor sees past it
    /// (free-space evidence) or for `memory_max_s`, not `memory_s`; the same place seen
    /// again refreshes it instead of adding a point, and a new echo within
    /// [`crate::perception::STANDING_AGAIN_M`] of a standing point stands too (instead of
    /// `other_speed_m_s` until its sensor has three echoes).
    pub memory: bool,
    /// Separation with directed speeds along the braking motion
    /// ([`crate::perception::Perception::govern`]): the ISO/TS 15066 distance with arm_2's
    /// speed toward each point, so that moving away or sideways is not slowed. Off: the
    /// paper's formula, arm_2's largest point speed toward every point.
    pub directional: bool,
    /// Parts no sensor has seen: every standing remembered point stands for what a link of
    /// arm_1 attached there can occupy, a ball of `unseen_m` — the radius is kept by paths
    /// and the governor alike (capped, like every radius, at the arm's own distance so that
    /// it can always move away), for standing points (a parked arm_1). Off: even 3 cm costs
    /// 3 (A) and 12 (B) points of SR on the tuning seeds and does not stop the wrist
    /// contacts, whose nearest sensed point is farther (see the README).
    pub unseen: bool,
}

impl Default for Separation {
    fn default() -> Self {
        Self {
            other_speed_m_s: 0.25,
            joint_speed: 1.0,
            joint_accel: 2.0,
            control_dt_s: 0.005,
            memory_s: 0.3,
            memory_max_s: 10.0,
            margin_m: 0.02,
            unseen_m: 0.03,
            evade_min_speed_m_s: 0.15,
            blind: false,
            memory: true,
            directional: true,
            unseen: false,
        }
    }
}

impl Separation {
    /// The paper's: no perception flag.
    pub fn paper() -> Self {
        Self {
            memory: false,
            directional: false,
            unseen: false,
            ..Self::default()
        }
    }

    /// Checks every number is finite and in range: speeds, accelerations and the control
    /// step positive (a zero or negative speed limit would drive arm_2 anywhere), the
    /// memory, margin and radii not negative, the margin and `unseen_m` at most 1 m, the
    /// control step at most 1 s, `memory_max_s` not shorter than `memory_s`.
    ///
    /// # Errors
    /// The first field out of range, its value and the range, as text.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("joint_speed", self.joint_speed, 100.0),
            ("joint_accel", self.joint_accel, 1e4),
            ("control_dt_s", self.control_dt_s, 1.0),
        ];
        for (field, v, max) in positive {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(format!("{field} = {v}: must be in (0, {max}]"));
            }
        }
        let not_negative = [
            ("other_speed_m_s", self.other_speed_m_s, 100.0),
            ("memory_s", self.memory_s, 3600.0),
            ("memory_max_s", self.memory_max_s, 3600.0),
            ("margin_m", self.margin_m, 1.0),
            ("unseen_m", self.unseen_m, 1.0),
            ("evade_min_speed_m_s", self.evade_min_speed_m_s, 100.0),
        ];
        for (field, v, max) in not_negative {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("{field} = {v}: must be in [0, {max}]"));
            }
        }
        if self.memory_max_s < self.memory_s {
            return Err(format!(
                "memory_max_s = {} is shorter than memory_s = {}",
                self.memory_max_s, self.memory_s
            ));
        }
        Ok(())
    }

    /// Reaction time `T_r` (s): a sensor period and a control step.
    pub fn reaction_s(&self, sensor: &dyn RangeSensor) -> f64 {
        sensor.period_s() + self.control_dt_s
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

    /// `Z_d` of a point seen at range `r` (m): the sensor's
    /// [`RangeSensor::uncertainty_m`].
    pub fn uncertainty(&self, sensor: &dyn RangeSensor, r: f64) -> f64 {
        sensor.uncertainty_m(r)
    }

    /// The safety distance `S` for a point seen at range `r` approaching at `v_h`, with
    /// arm_2's largest point speed `v_r` (`k` m/s per rad/s, see [`Self::stopping_s`]).
    ///
    /// ```
    /// use sera_sim::Separation;
    /// let (s, model) = (Separation::default(), sera_sensors::UltrasonicModel::default());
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
        sensor: &dyn RangeSensor,
        v_r: f64,
        k: f64,
        r: f64,
        v_h: f64,
    ) -> f64 {
        let (t_r, t_s) = (self.reaction_s(sensor), self.stopping_s(v_r, k));
        v_h * (t_r + t_s)
            + v_r * t_r
            + v_r * t_s / 2.0
            + self.uncertainty(sensor, r)
            + self.margin_m
    }

    /// The largest `v_r` with `S(v_r) ≤ d` for a point (range `r`, approach `v_h`): the
    /// positive root of the quadratic `S(v_r) = d` (`T_s` grows with `v_r`); negative when
    /// even a standing arm is too close.
    pub fn allowed_speed(&self, sensor: &dyn RangeSensor, d: f64, k: f64, r: f64, v_h: f64) -> f64 {
        let c = self.safety_distance(sensor, 0.0, k, r, v_h) - d;
        if c > 0.0 {
            return -c;
        }
        let t_r = self.reaction_s(sensor);
        if k <= 0.0 {
            return f64::INFINITY;
        }
        let a = 1.0 / (2.0 * k * self.joint_accel);
        let b = v_h / (k * self.joint_accel) + t_r;
        (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
    }
}
