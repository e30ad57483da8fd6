//! The motion and sensor signals of one demo episode, as functions of time.

/// How a demo episode ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The cube ends on the tray.
    Success,
    /// The gripper closes beside the cube.
    MissedGrasp,
    /// The cube slips out during transport.
    Drop,
    /// The cube is set down beside the tray.
    Misplaced,
}

impl Outcome {
    /// The name stored in the file's `outcome` attribute.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::MissedGrasp => "missed_grasp",
            Outcome::Drop => "drop",
            Outcome::Misplaced => "misplaced",
        }
    }
}

/// Everything that varies between demo episodes.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Seed for jitter and noise.
    pub seed: u64,
    /// Length, seconds.
    pub seconds: f64,
    /// How it ends.
    pub outcome: Outcome,
    /// Cube colour name and RGB.
    pub colour: (&'static str, [u8; 3]),
    /// Cube start (x, y) in table coordinates 0..1.
    pub start: (f64, f64),
    /// Tray centre (x, y).
    pub target: (f64, f64),
    /// Phase boundaries as fractions of the episode: reach | grasp | transport | place.
    pub phases: [f64; 3],
}

/// A small deterministic generator (SplitMix64), so demo files are reproducible.
pub struct Rng(u64);

impl Rng {
    /// Seeded.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    }
    /// Uniform in [-a, a].
    pub fn sym(&mut self, a: f64) -> f64 {
        (self.unit() * 2.0 - 1.0) * a
    }
}

fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The state of the scene at one instant.
#[derive(Clone, Copy, Debug)]
pub struct State {
    /// Gripper (x, y) over the table, 0..1.
    pub gripper: (f64, f64),
    /// Gripper height above the table, 0 (touching) .. 1.
    pub height: f64,
    /// Finger opening, metres (0.08 open).
    pub width: f64,
    /// Cube (x, y).
    pub cube: (f64, f64),
    /// Cube height above the table.
    pub cube_height: f64,
    /// Whether the cube is held.
    pub held: bool,
    /// Vertical contact force magnitude, N.
    pub force: f64,
}

impl Plan {
    /// The scene at time `t` seconds.
    pub fn state(&self, t: f64) -> State {
        let u = (t / self.seconds).clamp(0.0, 1.0);
        let [g0, t0, p0] = self.phases;
        let home = (0.15, 0.2);
        let miss = if self.outcome == Outcome::MissedGrasp { 0.09 } else { 0.0 };
        let grasp_at = (self.start.0 + miss, self.start.1);
        let place_at =
            if self.outcome == Outcome::Misplaced { (self.target.0 + 0.2, self.target.1 - 0.15) } else { self.target };
        let lerp = |a: (f64, f64), b: (f64, f64), s: f64| (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s);
        let (gripper, height, width) = if u < g0 {
            let s = smooth(u / g0);
            (lerp(home, grasp_at, s), 1.0 - 0.85 * s, 0.08)
        } else if u < t0 {
            let s = (u - g0) / (t0 - g0);
            let closing = smooth((s - 0.35) / 0.4);
            let closed = if miss > 0.0 { 0.0 } else { 0.045 };
            (grasp_at, 0.15 - 0.15 * smooth(s / 0.35), 0.08 - (0.08 - closed) * closing)
        } else if u < p0 {
            let s = smooth((u - t0) / (p0 - t0));
            let lift = (std::f64::consts::PI * s).sin() * 0.6;
            let closed = if miss > 0.0 { 0.0 } else { 0.045 };
            (lerp(grasp_at, place_at, s), lift, closed)
        } else {
            let s = (u - p0) / (1.0 - p0);
            let open = smooth((s - 0.2) / 0.3);
            let closed = if miss > 0.0 { 0.0 } else { 0.045 };
            let retreat = smooth((s - 0.5) / 0.5);
            (lerp(place_at, home, retreat), retreat * 0.9, closed + (0.08 - closed) * open)
        };
        let contact_from = g0 + (t0 - g0) * 0.55;
        let drop_at = t0 + (p0 - t0) * 0.45;
        let release_at = p0 + (1.0 - p0) * 0.3;
        let mut held = miss == 0.0 && u >= contact_from && u < release_at;
        if self.outcome == Outcome::Drop && u >= drop_at {
            held = false;
        }
        let (cube, cube_height) = if held {
            (gripper, height)
        } else if miss == 0.0 && u >= release_at {
            (if self.outcome == Outcome::Drop { self.dropped_at() } else { place_at }, 0.0)
        } else if self.outcome == Outcome::Drop && u >= drop_at {
            (self.dropped_at(), 0.0)
        } else {
            (self.start, 0.0)
        };
        // The wrist's reading: a rise at first contact, settling at the share of the grip the
        // wrist feels (5 N), plus the cube's weight (4 N) while it is off the surface. The
        // weight comes and goes with the height, so lift-off and set-down show in the force as
        // they do on a wrist sensor; a reading that stayed at the full held value from the
        // touch to the release (as it did up to issue 11) hid both, and the phase model had
        // nothing to place `transport` and `place` by.
        let force = if held {
            let since = (u - contact_from) * self.seconds;
            let airborne = (cube_height / 0.02).clamp(0.0, 1.0);
            5.0 * (1.0 - (-since / 0.08).exp()) + 2.5 * (-(since - 0.15).powi(2) / 0.005).exp() + 4.0 * airborne
        } else if miss > 0.0 && u >= contact_from && u < t0 {
            0.6 // fingers brush the table
        } else {
            0.0
        };
        State { gripper, height, width, cube, cube_height, held, force }
    }

    /// Where a dropped cube lands: partway along the transport path.
    fn dropped_at(&self) -> (f64, f64) {
        let s = smooth(0.45);
        (self.start.0 + (self.target.0 - self.start.0) * s, self.start.1 + (self.target.1 - self.start.1) * s + 0.05)
    }

    /// Seven joint angles (rad) for a gripper state: a smooth stand-in for inverse kinematics.
    pub fn joints(&self, s: &State) -> [f64; 7] {
        let (x, y) = s.gripper;
        [
            (x - 0.5) * 1.6,
            -0.4 + 0.9 * y - 0.5 * s.height,
            0.2 + 0.6 * s.height,
            -1.8 + 0.7 * y + 0.4 * s.height,
            0.1 * (x * 6.0).sin(),
            1.6 + 0.5 * s.height - 0.3 * y,
            0.78 + (x - 0.5) * 0.8,
        ]
    }
}
